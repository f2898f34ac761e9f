"""Unitree A1 (example-robot-data URDF) with legged_gym's `A1RoughCfg` values.

`a1`: rough curriculum terrain (warp_terrain heightfield) with the 187-point height scan, 235 obs. One
deviation from legged_gym: every robot starts on terrain level 0 (`terrain.max_init_terrain_level=0`, legged_gym
draws 0-5). Measured on H100s at 4096 envs (docs/benchmarks.md): with levels 0-5 the MLP's mean level fell to ~0
and it stood at iteration 299 (2026-12-14, before two fixes of the curriculum's resume); from level 0 it reached
level 3 at 909 and 5.2 at 1500 (2026-12-15). Pass `terrain.max_init_terrain_level=5` for legged_gym's start.
`a1_flat`: a plane, no height scan, 48 obs.
"""

from __future__ import annotations

from .config import LocomotionCfg
from .registry import register


def a1_cfg() -> LocomotionCfg:
    cfg = LocomotionCfg(name="a1")
    a = cfg.asset
    a.urdf = "a1_description/urdf/a1.urdf"
    a.foot_name = "foot"
    a.mirror_flip_joints = ("hip_joint",)  # abduction; thigh and calf pitch
    a.keep_fixed_joints = ("foot_fixed",)  # feet stay bodies of their own (contact sensing)
    a.penalize_contacts_on = ("thigh", "calf")
    a.terminate_after_contacts_on = ("base",)
    a.self_collisions = False
    cfg.init_state.pos = (0.0, 0.0, 0.42)
    cfg.init_state.default_joint_angles = {
        "FL_hip": 0.1,
        "RL_hip": 0.1,
        "FR_hip": -0.1,
        "RR_hip": -0.1,
        "FL_thigh": 0.8,
        "RL_thigh": 1.0,
        "FR_thigh": 0.8,
        "RR_thigh": 1.0,
        "FL_calf": -1.5,
        "RL_calf": -1.5,
        "FR_calf": -1.5,
        "RR_calf": -1.5,
    }
    cfg.control.stiffness = {"joint": 20.0}
    cfg.control.damping = {"joint": 0.5}
    cfg.control.action_scale = 0.25
    r = cfg.rewards
    r.soft_dof_pos_limit = 0.9
    r.base_height_target = 0.25
    r.torques = -0.0002
    r.dof_pos_limits = -10.0
    cfg.terrain.max_init_terrain_level = 0  # see the module docstring
    return cfg


def a1_flat_cfg() -> LocomotionCfg:
    cfg = a1_cfg()
    cfg.name = "a1_flat"
    cfg.terrain.mesh_type = "plane"
    cfg.terrain.measure_heights = False
    cfg.terrain.curriculum = False
    return cfg


register("a1", a1_cfg)
register("a1_flat", a1_flat_cfg)
