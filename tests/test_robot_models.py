"""The authored MJCF robots (tasks/robot_models/cassie.xml, mit_humanoid.xml) on the CPU.

Reference numbers are those of /work/shared/reference/robots.md (sections 3.4, 3.5) and
locomotion.md (legged_gym Cassie, MIT Humanoid PBRS): masses, joint order, ranges, torque
limits, rotor inertias, standing height, and a 2 s PD stand on a plane with SolverMuJoCo
(C MuJoCo), torques computed each physics step like the env does.
"""

import math
import warnings

import mujoco
import numpy as np
import pytest
import warp as wp

import newton
from tasks.mjcf_models import CASSIE, MIT_HUMANOID, add_mjcf_robot

wp.config.quiet = True

# documented values, independent of tasks.mjcf_models
REFERENCE = {
    "cassie": dict(
        robot=CASSIE,
        # Menagerie full model ~33.3 kg; the file lumps the loop parts the tree drops onto the tree links
        total_mass=33.3,
        joints=[
            f"{j}_{s}"
            for s in ("left", "right")
            for j in ("hip_abduction", "hip_rotation", "hip_flexion", "thigh_joint", "ankle_joint", "toe_joint")
        ],
        # legged_gym tree ranges [rad]; abduction mirrored left/right
        ranges={
            "hip_abduction_left": (-0.2618, 0.3927),
            "hip_abduction_right": (-0.3927, 0.2618),
            "hip_rotation": (-0.3927, 0.3927),
            "hip_flexion": (-0.8727, 1.3963),
            "thigh_joint": (-2.8623, -0.6458),
            "ankle_joint": (0.6458, 2.8623),
            "toe_joint": (-2.4435, -0.5236),
        },
        efforts={
            "hip_abduction": 112,
            "hip_rotation": 112,
            "hip_flexion": 195,
            "thigh_joint": 195,
            "ankle_joint": 195,
            "toe_joint": 45,
        },
        armature={
            "hip_abduction": 0.038125,
            "hip_rotation": 0.038125,
            "hip_flexion": 0.09344,
            "thigh_joint": 0.09344,
            "ankle_joint": 0.0,
            "toe_joint": 0.01225,
        },
        standing_height=0.855,  # "computed LG stand height" at legged_gym's default angles
        kp={"hip_abduction": 100, "hip_rotation": 100, "hip_flexion": 200, "thigh_joint": 200, "ankle_joint": 200, "toe_joint": 40},
        kd={"hip_abduction": 3, "hip_rotation": 3, "hip_flexion": 6, "thigh_joint": 6, "ankle_joint": 6, "toe_joint": 1},
        dt=0.005,
    ),
    "mit_humanoid": dict(
        robot=MIT_HUMANOID,
        total_mass=24.27,
        joints=[f"{s}_{j}" for s in ("left", "right") for j in ("hip_yaw", "hip_abad", "hip_pitch", "knee", "ankle")],
        ranges={"hip_yaw": (-6.28, 6.28), "hip_abad": (-6.28, 6.28), "hip_pitch": (-6.28, 6.28), "knee": (0.0, 3.0), "ankle": (-1.5, 1.5)},
        efforts={"hip_yaw": 34, "hip_abad": 34, "hip_pitch": 72, "knee": 144, "ankle": 68},
        armature={"hip_yaw": 0.01188, "hip_abad": 0.01188, "hip_pitch": 0.0198, "knee": 0.0792, "ankle": 0.04752},
        standing_height=0.69,  # "computed contact height" at the pbrs default pose
        kp={"hip": 30, "knee": 30, "ankle": 30},
        kd={"hip": 5, "knee": 5, "ankle": 5},
        dt=0.001,  # pbrs sim dt
    ),
}
NAMES = list(REFERENCE)


def lookup(name, table):
    """First entry whose key is a substring of `name` (the env's convention)."""
    for key, value in table.items():
        if key in name:
            return value
    raise KeyError(name)


def short(label):
    return label.rsplit("/", 1)[-1]


def quat_rotate(q, v):
    """Rotate v by the xyzw quaternion q."""
    xyz, w = np.asarray(q[:3], float), float(q[3])
    t = 2.0 * np.cross(xyz, v)
    return v + w * t + np.cross(xyz, t)


def build(name, ground=False):
    """Newton model of one robot at its default pose; also its hinge layout."""
    ref = REFERENCE[name]
    b = newton.ModelBuilder()
    newton.solvers.SolverMuJoCo.register_custom_attributes(b)
    b.default_shape_cfg.density = 0.0
    b.rigid_gap = 0.0
    add_mjcf_robot(b, ref["robot"])
    hinges = [j for j, t in enumerate(b.joint_type) if t == newton.JointType.REVOLUTE]
    layout = dict(
        names=[short(b.joint_label[j]) for j in hinges],
        q=np.array([b.joint_q_start[j] for j in hinges]),
        qd=np.array([b.joint_qd_start[j] for j in hinges]),
        joint_types=list(b.joint_type),
    )
    layout["q0"] = np.array([lookup(n, ref["robot"].default_joint_angles) for n in layout["names"]])
    for k in range(len(hinges)):
        b.joint_q[layout["q"][k]] = layout["q0"][k]
        b.joint_target_mode[layout["qd"][k]] = int(newton.JointTargetMode.EFFORT)
    if ground:
        b.add_ground_plane()
    return b.finalize(device="cpu"), layout


def lowest_point(model, state):
    """Lowest z over the robot's collision shapes (boxes, capsules, spheres)."""
    body_q = state.body_q.numpy()
    types, scales = model.shape_type.numpy(), model.shape_scale.numpy()
    xforms, bodies = model.shape_transform.numpy(), model.shape_body.numpy()
    z_min = math.inf
    for s in range(model.shape_count):
        b = bodies[s]
        if b < 0:
            continue
        pb, qb = body_q[b, :3], body_q[b, 3:]
        centre = pb + quat_rotate(qb, xforms[s, :3])
        axes = [quat_rotate(qb, quat_rotate(xforms[s, 3:], e)) for e in np.eye(3)]
        sc = scales[s]
        if types[s] == newton.GeoType.BOX:
            z = centre[2] - sum(abs(axes[i][2]) * sc[i] for i in range(3))
        elif types[s] == newton.GeoType.CAPSULE:
            z = centre[2] - abs(axes[2][2]) * sc[1] - sc[0]
        elif types[s] == newton.GeoType.SPHERE:
            z = centre[2] - sc[0]
        else:
            raise AssertionError(f"unexpected collision shape type {types[s]}")
        z_min = min(z_min, z)
    return z_min


@pytest.fixture(scope="module", params=NAMES)
def robot(request):
    model, layout = build(request.param)
    return request.param, model, layout


@pytest.mark.parametrize("name", NAMES)
def test_compiles_in_mujoco(name):
    m = mujoco.MjModel.from_xml_path(str(REFERENCE[name]["robot"].path))
    assert m.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
    assert [m.joint(i).name for i in range(1, m.njnt)] == REFERENCE[name]["joints"]
    assert m.body_mass.sum() == pytest.approx(REFERENCE[name]["total_mass"], rel=0.01)
    d = mujoco.MjData(m)
    mujoco.mj_step(m, d)
    assert np.isfinite(d.qpos).all()


def test_total_mass(robot):
    name, model, _ = robot
    total = float(model.body_mass.numpy().sum())
    assert total == pytest.approx(REFERENCE[name]["total_mass"], rel=0.01)
    assert total == pytest.approx(REFERENCE[name]["robot"].total_mass, abs=1e-3)
    assert (model.body_mass.numpy() > 0).all()


def test_joint_layout(robot):
    name, model, layout = robot
    ref = REFERENCE[name]
    assert layout["joint_types"][0] == newton.JointType.FREE
    assert layout["names"] == ref["joints"] == list(ref["robot"].joint_names)
    others = layout["joint_types"][1:]
    assert sum(t == newton.JointType.REVOLUTE for t in others) == len(ref["joints"])
    # the humanoid's arms are welded bodies; nothing else may move
    assert all(t in (newton.JointType.REVOLUTE, newton.JointType.FIXED) for t in others)
    assert model.joint_dof_count == 6 + len(ref["joints"])
    body_names = [short(lbl) for lbl in model.body_label]
    assert body_names[0] == ref["robot"].base_name
    assert sum(ref["robot"].foot_name in n for n in body_names) == 2


def test_limits_efforts_armature(robot):
    name, model, layout = robot
    ref = REFERENCE[name]
    lower, upper = model.joint_limit_lower.numpy(), model.joint_limit_upper.numpy()
    effort, armature = model.joint_effort_limit.numpy(), model.joint_armature.numpy()
    for n, d in zip(layout["names"], layout["qd"], strict=True):
        lo, hi = lookup(n, ref["ranges"])
        assert lower[d] == pytest.approx(lo, abs=1e-4) and upper[d] == pytest.approx(hi, abs=1e-4), n
        assert effort[d] == pytest.approx(lookup(n, ref["efforts"]), abs=1e-4), n
        assert armature[d] == pytest.approx(lookup(n, ref["armature"]), abs=1e-6), n
        q0 = lookup(n, ref["robot"].default_joint_angles)
        assert lo < q0 < hi, f"default angle of {n} outside its range"


def test_standing_height(robot):
    """Base height with the lowest collision geom on z = 0, at the task's default pose."""
    name, model, _ = robot
    state = model.state()
    newton.eval_fk(model, state.joint_q, state.joint_qd, state)
    height = float(state.body_q.numpy()[0, 2]) - lowest_point(model, state)
    assert height == pytest.approx(REFERENCE[name]["standing_height"], abs=0.01)
    assert height == pytest.approx(REFERENCE[name]["robot"].standing_height, abs=2e-3)


@pytest.mark.parametrize("name", NAMES)
def test_stands_for_2s_with_pd(name):
    """Default pose held by the documented PD gains (tau = Kp (q0 - q) - Kd qd, clipped) on a plane.

    PD alone does not make these poses stable equilibria: the rigid pitch about the ankle (toe)
    axes has stiffness 2 Kp = 60 (Cassie 80) N m/rad against m g h of about 150 (220), so the
    robots stay up only because the models start balanced (COM above those axes); they tip after
    ~2-3 s. The env's policy has to balance them, as in legged_gym/pbrs.
    """
    ref = REFERENCE[name]
    model, layout = build(name, ground=True)
    state, state_next = model.state(), model.state()
    newton.eval_fk(model, state.joint_q, state.joint_qd, state)
    q = state.joint_q.numpy()
    q[2] += 0.005 - lowest_point(model, state)  # feet 5 mm above the ground
    state.joint_q.assign(q)
    newton.eval_fk(model, state.joint_q, state.joint_qd, state)
    control = model.control()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        solver = newton.solvers.SolverMuJoCo(model, use_mujoco_cpu=True)
    kp = np.array([lookup(n, ref["kp"]) for n in layout["names"]])
    kd = np.array([lookup(n, ref["kd"]) for n in layout["names"]])
    limit = model.joint_effort_limit.numpy()[layout["qd"]]
    joint_f = np.zeros(model.joint_dof_count, np.float32)
    dt = ref["dt"]
    z_start = float(state.body_q.numpy()[0, 2])
    heights, gravity_z = [], []
    for _ in range(int(round(2.0 / dt))):
        jq, jqd = state.joint_q.numpy(), state.joint_qd.numpy()
        tau = kp * (layout["q0"] - jq[layout["q"]]) - kd * jqd[layout["qd"]]
        joint_f[layout["qd"]] = np.clip(tau, -limit, limit)
        control.joint_f.assign(joint_f)
        solver.step(state, state_next, control, None, dt)
        state, state_next = state_next, state
        base = state.body_q.numpy()[0]
        heights.append(base[2])
        gravity_z.append(quat_rotate(base[3:] * [-1, -1, -1, 1], np.array([0.0, 0.0, -1.0]))[2])
    heights, gravity_z = np.array(heights), np.array(gravity_z)
    assert np.isfinite(heights).all()
    assert np.abs(heights / z_start - 1.0).max() < 0.15, f"base height left +-15 %: {heights.min():.3f}..{heights.max():.3f}"
    assert gravity_z.max() < -0.9, f"base tipped: projected gravity z reached {gravity_z.max():.3f}"
