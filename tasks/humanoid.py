"""MIT Humanoid (10 leg joints, fixed arms; authored in tasks/robot_models/mit_humanoid.xml) with the
PBRS humanoid setup (Jeon et al. 2023, "Benchmarking Potential Based Rewards for Learning Humanoid
Locomotion", legged_gym port se-hwan/pbrs-humanoid).

sim dt 0.001 s, decimation 10 (100 Hz policy), Kp 30 / Kd 5, action scale 1, actions clipped to +-10,
5 s episodes with commands resampled every 5 s (v_x in [0, 4.5], v_y +-0.75, yaw +-2, no heading
mode), pushes every 2.5 s, no friction or mass randomisation, flat ground, its "true" reward terms
(tracking 10 / 5 with the lin-vel error normalised by 1 + |cmd|, action rate, torques, limits,
termination -100) and hidden sizes (256, 256, 256) with learning rate 1e-5.
PBRS parts: the 38-value observation layout (observations.layout = "pbrs_humanoid": base z / 0.6565,
body lin / ang velocity, projected gravity, commands, contact schedule, sin / cos of a 1 s gait phase,
absolute joint positions and velocities, 2 foot contact flags) with the reference's noise
(base_z 0.05, dof_pos 0.005, dof_vel 0.01, lin_vel 0.1, ang_vel 0.05, gravity 0.05, contact 0.1);
the potential-based terms ori_pb, base_height_pb, joint_reg_pb at weight 1 (phis in tasks/rewards.py,
sigma 0.5, base height target 0.62 m); and the terminations |v| > 10 m/s, |omega| > 5 rad/s,
|g_x| or |g_y| > 0.7, base z < 0.3 m, besides contacts on base, legs and arms.
Not reproduced: action_rate2, the ang-vel error's 2/pi scaling, the reference's reset_to_range
initial-state sampling and its random initial phase (rsl-rl's random initial episode lengths stand in).
"""

from __future__ import annotations

from .config import LocomotionCfg
from .mjcf_models import MIT_HUMANOID
from .mjcf_task import apply_mjcf_robot
from .registry import register


def humanoid_cfg() -> LocomotionCfg:
    cfg = apply_mjcf_robot(LocomotionCfg(name="humanoid"), MIT_HUMANOID)
    cfg.asset.mirror_flip_joints = ("hip_abad",)  # the right hip yaw axis is -z already (the model's mirrored sign)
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
    r.tracking_lin_vel_normalized = True
    r.ori_pb = 1.0
    r.base_height_pb = 1.0
    r.joint_reg_pb = 1.0
    r.pbrs_sigma = 0.5
    o = cfg.observations
    o.layout = "pbrs_humanoid"
    o.base_z_scale = 1.0 / 0.6565
    o.gait_period = 1.0
    ns = cfg.noise.scales
    ns.base_z, ns.dof_pos, ns.dof_vel, ns.contact = 0.05, 0.005, 0.01, 0.1
    ns.lin_vel, ns.ang_vel, ns.gravity = 0.1, 0.05, 0.05
    t = cfg.termination
    t.max_lin_vel, t.max_ang_vel, t.max_tilt, t.min_base_height = 10.0, 5.0, 0.7, 0.3
    return cfg


register("humanoid", humanoid_cfg, train_defaults={
    "policy.actor_hidden_dims": [256, 256, 256], "policy.critic_hidden_dims": [256, 256, 256],
    "ppo.learning_rate": 1e-5, "max_iterations": 1000})
