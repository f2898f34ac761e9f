"""Fill a task config's robot part from one of the project's MJCF robots (tasks/mjcf_models.py)."""

from __future__ import annotations

from .config import LocomotionCfg
from .mjcf_models import MjcfRobot


def apply_mjcf_robot(cfg: LocomotionCfg, robot: MjcfRobot) -> LocomotionCfg:
    a = cfg.asset
    a.urdf = str(robot.path)
    a.base_name = robot.base_name
    a.foot_name = robot.foot_name
    a.keep_fixed_joints = ()
    a.terminate_after_contacts_on = robot.terminate_after_contacts_on
    a.penalize_contacts_on = robot.penalize_contacts_on
    a.armature = None  # rotor inertias come from the file
    a.joint_damping = None
    cfg.init_state.pos = robot.init_pos
    cfg.init_state.default_joint_angles = dict(robot.default_joint_angles)
    cfg.control.stiffness = dict(robot.stiffness)
    cfg.control.damping = dict(robot.damping)
    cfg.control.action_scale = robot.action_scale
    cfg.sim.dt = robot.sim_dt
    cfg.sim.decimation = robot.decimation
    cfg.rewards.base_height_target = robot.base_height_target
    return cfg
