"""Build one robot as a Newton `ModelBuilder` from a task config, and describe its layout.

Everything robot-specific comes from the config (`AssetCfg`, `InitStateCfg`, `ControlCfg`); adding
a robot is adding a task file, not code here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import newton

from .assets import load_urdf_xml, urdf_path
from .config import LocomotionCfg


@dataclass
class RobotInfo:
    """Per-robot layout (indices local to one env) and actuator constants, in actuated-DoF order."""

    joint_names: list[str]  # actuated joints (one DoF each)
    body_names: list[str]
    coords_per_env: int  # joint_q entries per env (7 free-joint coordinates + actuated)
    dofs_per_env: int  # joint_qd entries per env
    bodies_per_env: int
    shapes_per_env: int
    base_body: int
    q_index: np.ndarray  # (A,) joint_q offset of each actuated joint inside an env
    qd_index: np.ndarray  # (A,) joint_qd offset
    default_dof_pos: np.ndarray  # (A,)
    kp: np.ndarray
    kd: np.ndarray
    effort_limit: np.ndarray
    velocity_limit: np.ndarray
    pos_lower: np.ndarray
    pos_upper: np.ndarray
    termination_bodies: list[int]
    penalized_bodies: list[int]
    feet_bodies: list[int]

    @property
    def num_actions(self) -> int:
        return len(self.joint_names)


def _match(name: str, table: dict[str, float], what: str) -> float:
    """The value of the longest key of `table` contained in the joint `name`: the most specific entry wins,
    whatever the dict's order ({"joint": 20, "knee_joint": 30} gives knees 30 and the rest 20)."""
    hits = [key for key in table if key in name]
    if not hits:
        raise KeyError(f"no {what} entry matches joint {name!r} (keys: {list(table)})")
    return float(table[max(hits, key=len)])


def _short(label: str) -> str:
    return label.rsplit("/", 1)[-1]


def build_robot(cfg: LocomotionCfg) -> tuple[newton.ModelBuilder, RobotInfo]:
    """One robot at the origin in its default pose, with effort-mode joints (torques come from Control.joint_f)."""
    a, init, ctrl = cfg.asset, cfg.init_state, cfg.control
    rb = newton.ModelBuilder(gravity=(0.0, 0.0, cfg.sim.gravity))
    newton.solvers.SolverMuJoCo.register_custom_attributes(rb)
    # links without <inertial> must not get density-based mass from their collision shapes
    rb.default_shape_cfg.density = 0.0
    rb.default_shape_cfg.mu = cfg.terrain.friction
    rb.rigid_gap = cfg.sim.contact_gap
    path = urdf_path(a)
    if path.suffix == ".xml":  # MJCF models authored for this project (tasks/robot_models/)
        rb.add_mjcf(str(path), floating=True, enable_self_collisions=a.self_collisions,
                    collapse_fixed_joints=False, hide_visuals=True)
    else:
        rb.add_urdf(load_urdf_xml(a), floating=True, enable_self_collisions=a.self_collisions,
                    collapse_fixed_joints=False, hide_visuals=True)
    keep = [lbl for lbl in rb.joint_label if any(s in _short(lbl) for s in a.keep_fixed_joints)]
    rb.collapse_fixed_joints(joints_to_keep=keep)

    body_names = [_short(lbl) for lbl in rb.body_label]
    base = [i for i, n in enumerate(body_names) if n == a.base_name]
    if not base:
        raise KeyError(f"base body {a.base_name!r} not in {body_names}")
    if rb.joint_type[0] != newton.JointType.FREE:
        raise ValueError("the robot's first joint must be its free base joint")

    names, q_idx, qd_idx = [], [], []
    for j, jtype in enumerate(rb.joint_type):
        if jtype in (newton.JointType.REVOLUTE, newton.JointType.PRISMATIC):
            names.append(_short(rb.joint_label[j]))
            q_idx.append(rb.joint_q_start[j])
            qd_idx.append(rb.joint_qd_start[j])
    q_idx, qd_idx = np.asarray(q_idx, np.int32), np.asarray(qd_idx, np.int32)

    default = np.array([_match(n, init.default_joint_angles, "default_joint_angles") for n in names], np.float32)
    kp = np.array([_match(n, ctrl.stiffness, "control.stiffness") for n in names], np.float32)
    kd = np.array([_match(n, ctrl.damping, "control.damping") for n in names], np.float32)
    effort = np.array([rb.joint_effort_limit[i] for i in qd_idx], np.float32) * ctrl.effort_limit_scale
    vel = np.array([rb.joint_velocity_limit[i] for i in qd_idx], np.float32)
    lower = np.array([rb.joint_limit_lower[i] for i in qd_idx], np.float32)
    upper = np.array([rb.joint_limit_upper[i] for i in qd_idx], np.float32)

    # default pose; the PD law is ours (a kernel writing Control.joint_f), so no MuJoCo actuators
    rb.joint_q[0:3] = list(init.pos)
    rb.joint_q[3:7] = list(init.rot)
    for k in range(len(names)):
        rb.joint_q[q_idx[k]] = float(default[k])
        rb.joint_target_q[q_idx[k]] = float(default[k])
        rb.joint_target_mode[qd_idx[k]] = int(newton.JointTargetMode.EFFORT)
        rb.joint_target_ke[qd_idx[k]] = 0.0
        rb.joint_target_kd[qd_idx[k]] = 0.0
        if a.armature is not None:
            rb.joint_armature[qd_idx[k]] = a.armature
        if a.joint_damping is not None:
            rb.joint_damping[qd_idx[k]] = a.joint_damping

    def bodies(patterns: tuple[str, ...]) -> list[int]:
        return [i for i, n in enumerate(body_names) if any(p in n for p in patterns)]

    feet = bodies((a.foot_name,))
    if not feet:
        raise KeyError(f"no body matches foot_name {a.foot_name!r} in {body_names}; keep its fixed joint")
    info = RobotInfo(
        joint_names=names,
        body_names=body_names,
        coords_per_env=len(rb.joint_q),
        dofs_per_env=len(rb.joint_qd),
        bodies_per_env=rb.body_count,
        shapes_per_env=rb.shape_count,
        base_body=base[0],
        q_index=q_idx,
        qd_index=qd_idx,
        default_dof_pos=default,
        kp=kp,
        kd=kd,
        effort_limit=effort,
        velocity_limit=vel,
        pos_lower=lower,
        pos_upper=upper,
        termination_bodies=bodies(a.terminate_after_contacts_on),
        penalized_bodies=[b for b in bodies(a.penalize_contacts_on) if b not in feet],
        feet_bodies=feet,
    )
    return rb, info
