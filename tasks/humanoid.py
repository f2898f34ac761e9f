"""MIT Humanoid (10 leg joints, fixed arms; authored in tasks/robot_models/mit_humanoid.xml) with the
PBRS humanoid setup's simulation, control and command values (Jeon et al. 2023, legged_gym port).

sim dt 0.001 s, decimation 10 (100 Hz policy), Kp 30 / Kd 5, action scale 1, actions clipped to +-10,
5 s episodes with commands resampled every 5 s (v_x in [0, 4.5], v_y +-0.75, yaw +-2, no heading
mode), pushes every 2.5 s, no friction or mass randomisation, flat ground, its "true" reward terms
(tracking 10 / 5, action rate, torques, limits, termination -100) and hidden sizes (256, 256, 256)
with learning rate 1e-5. Not implemented yet: the PBRS 38-dimensional observation layout and the
potential-based shaping terms; the task uses the legged_gym observation layout (42 values).
"""

from __future__ import annotations

from .config import LocomotionCfg
from .mjcf_models import MIT_HUMANOID
from .mjcf_task import apply_mjcf_robot
from .registry import register


def humanoid_cfg() -> LocomotionCfg:
    cfg = apply_mjcf_robot(LocomotionCfg(name="humanoid"), MIT_HUMANOID)
    cfg.env.episode_length_s = 5.0
    cfg.terrain.mesh_type = "plane"
    cfg.terrain.measure_heights = False
    cfg.terrain.curriculum = False
    cfg.control.clip_actions = 10.0
    c = cfg.commands
    c.resampling_time = 5.0
    c.heading_command = False
    c.small_command_threshold = 0.5
    c.ranges.lin_vel_x = (0.0, 4.5)
    c.ranges.lin_vel_y = (-0.75, 0.75)
    c.ranges.ang_vel_yaw = (-2.0, 2.0)
    d = cfg.domain_rand
    d.randomize_friction = False
    d.randomize_base_mass = False
    d.push_robots = True
    d.push_interval_s = 2.5
    d.max_push_vel_xy = 0.5
    r = cfg.rewards
    r.only_positive_rewards = False
    r.soft_dof_pos_limit = 0.9
    r.soft_dof_vel_limit = 0.9
    r.soft_torque_limit = 0.8
    r.tracking_sigma = 0.5
    r.tracking_lin_vel = 10.0
    r.tracking_ang_vel = 5.0
    r.action_rate = -1e-3
    r.torques = -1e-4
    r.dof_pos_limits = -10.0
    r.torque_limits = -1e-2
    r.termination = -100.0
    r.lin_vel_z = 0.0
    r.ang_vel_xy = 0.0
    r.dof_acc = 0.0
    r.feet_air_time = 0.0
    r.collision = 0.0
    return cfg


register("humanoid", humanoid_cfg, train_defaults={
    "policy.actor_hidden_dims": [256, 256, 256], "policy.critic_hidden_dims": [256, 256, 256],
    "ppo.learning_rate": 1e-5, "max_iterations": 1000})
