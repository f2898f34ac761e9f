"""Agility Cassie (12-joint tree authored in tasks/robot_models/cassie.xml) with legged_gym's Cassie setup.

169 observations (48 + an 11 x 11 height scan over 1 m x 1 m), Cassie's gains, reward overrides
(no_fly 0.25, feet_air_time 5, termination -200, ...), pyramid-stairs curriculum terrain as in the paper.
"""

from __future__ import annotations

from .config import LocomotionCfg
from .mjcf_models import CASSIE
from .mjcf_task import apply_mjcf_robot
from .registry import register


def cassie_cfg() -> LocomotionCfg:
    cfg = apply_mjcf_robot(LocomotionCfg(name="cassie"), CASSIE)
    cfg.asset.mirror_flip_joints = ("hip_abduction", "hip_rotation")
    grid = [round(-0.5 + 0.1 * i, 1) for i in range(11)]
    cfg.observations.height_points_x = list(grid)
    cfg.observations.height_points_y = list(grid)
    cfg.terrain.params = {"proportions": {"stairs_up": 0.5, "stairs_down": 0.5}}  # pyramid stairs
    # as tasks/a1.py, every robot starts on terrain level 0 (legged_gym draws 0-5): the start of the Cassie runs
    # that climbed to level 3 (MLP) and 2.5 (PopSAN) on 2026-12-22 (docs/benchmarks.md)
    cfg.terrain.max_init_terrain_level = 0
    r = cfg.rewards
    r.only_positive_rewards = False
    r.soft_dof_pos_limit = 0.95
    r.soft_dof_vel_limit = 0.9
    r.soft_torque_limit = 0.9
    r.max_contact_force = 300.0
    r.termination = -200.0
    r.tracking_ang_vel = 1.0
    r.torques = -5e-6
    r.dof_acc = -2e-7
    r.lin_vel_z = -0.5
    r.feet_air_time = 5.0
    r.dof_pos_limits = -1.0
    r.no_fly = 0.25
    r.dof_vel = 0.0
    r.ang_vel_xy = 0.0
    r.feet_contact_forces = 0.0
    return cfg


register("cassie", cassie_cfg)
