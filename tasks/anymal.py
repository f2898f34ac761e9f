"""ANYmal B and C (example-robot-data URDFs) with legged_gym's ANYmal values.

legged_gym drives ANYmal C through a learned LSTM actuator network (`anydrive_v3_lstm.pt`) that is
not available here; these tasks use the PD law of every other robot (Kp 80, Kd 2) instead.

`anymal_c`, `anymal_b`: rough curriculum terrain with the height scan; `anymal_c_flat`: plane, 48 obs,
legged_gym's `AnymalCFlatCfg` overrides (orientation -5, torques -2.5e-5, feet_air_time 2, friction
[0, 1.5], no heading command, commands resampled every 4 s, yaw rate +-1.5).
"""

from __future__ import annotations

from .config import LocomotionCfg
from .registry import register

DEFAULT_ANGLES = {
    "HAA": 0.0,
    "LF_HFE": 0.4,
    "RF_HFE": 0.4,
    "LH_HFE": -0.4,
    "RH_HFE": -0.4,
    "LF_KFE": -0.8,
    "RF_KFE": -0.8,
    "LH_KFE": 0.8,
    "RH_KFE": 0.8,
}


def _anymal(name: str, urdf: str, foot_joint: str) -> LocomotionCfg:
    cfg = LocomotionCfg(name=name)
    a = cfg.asset
    a.urdf = urdf
    a.foot_name = "FOOT"
    a.mirror_flip_joints = ("HAA",)  # hip abduction-adduction; HFE and KFE pitch
    a.keep_fixed_joints = (foot_joint,)
    a.penalize_contacts_on = ("SHANK", "THIGH")
    a.terminate_after_contacts_on = ("base",)
    a.self_collisions = False
    cfg.init_state.pos = (0.0, 0.0, 0.6)
    cfg.init_state.default_joint_angles = dict(DEFAULT_ANGLES)
    cfg.control.stiffness = {"HAA": 80.0, "HFE": 80.0, "KFE": 80.0}
    cfg.control.damping = {"HAA": 2.0, "HFE": 2.0, "KFE": 2.0}
    cfg.control.action_scale = 0.5
    cfg.domain_rand.randomize_base_mass = True
    cfg.domain_rand.added_mass_range = (-5.0, 5.0)
    cfg.rewards.base_height_target = 0.5
    cfg.rewards.max_contact_force = 500.0
    # as tasks/a1.py, every robot starts on terrain level 0 (legged_gym draws 0-5): the start of every ANYmal-C
    # run that climbed (level 5.0 for the MLP at 650, 3.98 for the PopSAN; docs/benchmarks.md, 2026-12-22)
    cfg.terrain.max_init_terrain_level = 0
    return cfg


def anymal_c_cfg() -> LocomotionCfg:
    return _anymal("anymal_c", "anymal_c_simple_description/urdf/anymal.urdf", "shank_fixed_")


def anymal_b_cfg() -> LocomotionCfg:
    return _anymal("anymal_b", "anymal_b_simple_description/robots/anymal.urdf", "ADAPTER_TO_FOOT")


def anymal_c_flat_cfg() -> LocomotionCfg:
    cfg = anymal_c_cfg()
    cfg.name = "anymal_c_flat"
    cfg.terrain.mesh_type = "plane"
    cfg.terrain.measure_heights = False
    cfg.terrain.curriculum = False
    cfg.asset.self_collisions = True
    cfg.domain_rand.friction_range = (0.0, 1.5)
    cfg.commands.heading_command = False
    cfg.commands.resampling_time = 4.0
    cfg.commands.ranges.ang_vel_yaw = (-1.5, 1.5)
    r = cfg.rewards
    r.orientation = -5.0
    r.torques = -2.5e-5
    r.feet_air_time = 2.0
    return cfg


register("anymal_c", anymal_c_cfg)
register("anymal_b", anymal_b_cfg)
register("anymal_c_flat", anymal_c_flat_cfg, train_defaults={
    "policy.actor_hidden_dims": [128, 64, 32], "policy.critic_hidden_dims": [128, 64, 32], "max_iterations": 300})
