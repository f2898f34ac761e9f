"""The env's own Warp kernels: actions -> PD targets and torques, the root state, terminations, resets, pushes.

`tasks.env.LocomotionEnv` launches them (the observation, reward and command kernels have modules of their own:
tasks/observations.py, tasks/rewards.py, tasks/commands.py). One thread per env, or per (env, joint).
"""

from __future__ import annotations

import warp as wp


@wp.kernel
def process_actions_kernel(
    actions_in: wp.array2d[float],
    clip: float,
    scale: float,
    default_pos: wp.array[float],
    actions: wp.array2d[float],
    targets: wp.array2d[float],
    nan_count: wp.array[wp.int32],
):
    e, j = wp.tid()
    a = actions_in[e, j]
    if not wp.isfinite(a):
        a = 0.0
        wp.atomic_add(nan_count, 0, 1)
    a = wp.clamp(a, -clip, clip)
    actions[e, j] = a
    targets[e, j] = a * scale + default_pos[j]


@wp.kernel
def pd_torque_kernel(
    joint_q: wp.array[float],
    joint_qd: wp.array[float],
    targets: wp.array2d[float],
    q_index: wp.array[wp.int32],
    qd_index: wp.array[wp.int32],
    coords_per_env: int,
    dofs_per_env: int,
    kp: wp.array[float],
    kd: wp.array[float],
    strength: wp.array2d[float],
    effort_limit: wp.array[float],
    joint_f: wp.array[float],
    torques: wp.array2d[float],
):
    e, j = wp.tid()
    qi = e * coords_per_env + q_index[j]
    di = e * dofs_per_env + qd_index[j]
    tau = strength[e, j] * (kp[j] * (targets[e, j] - joint_q[qi]) - kd[j] * joint_qd[di])
    tau = wp.clamp(tau, -effort_limit[j], effort_limit[j])
    joint_f[di] = tau
    torques[e, j] = tau


@wp.func
def finite_vec(v: wp.vec3, bound: float):
    return wp.isfinite(v) and wp.abs(v[0]) < bound and wp.abs(v[1]) < bound and wp.abs(v[2]) < bound


@wp.kernel
def root_state_kernel(
    joint_q: wp.array[float],
    joint_qd: wp.array[float],
    coords_per_env: int,
    dofs_per_env: int,
    bound: float,
    base_pos: wp.array[wp.vec3],
    base_quat: wp.array[wp.quat],
    lin_vel_b: wp.array[wp.vec3],
    ang_vel_b: wp.array[wp.vec3],
    proj_gravity: wp.array[wp.vec3],
    invalid: wp.array[wp.int32],
):
    # the free joint's coordinates are the base pose (xyzw quaternion) and its COM twist in world frame
    e = wp.tid()
    qb = e * coords_per_env
    db = e * dofs_per_env
    bad = int(0)
    for i in range(coords_per_env):
        if not wp.isfinite(joint_q[qb + i]):
            bad = 1
    for i in range(dofs_per_env):
        if not wp.isfinite(joint_qd[db + i]):
            bad = 1
    p = wp.vec3(joint_q[qb], joint_q[qb + 1], joint_q[qb + 2])
    q = wp.quat(joint_q[qb + 3], joint_q[qb + 4], joint_q[qb + 5], joint_q[qb + 6])
    v = wp.vec3(joint_qd[db], joint_qd[db + 1], joint_qd[db + 2])
    w = wp.vec3(joint_qd[db + 3], joint_qd[db + 4], joint_qd[db + 5])
    if not (finite_vec(p, bound) and finite_vec(v, bound) and finite_vec(w, bound)):
        bad = 1
    qn = wp.length(q)
    if bad != 0 or qn < 1.0e-6:
        invalid[e] = 1
        p = wp.vec3(0.0)
        q = wp.quat_identity()
        v = wp.vec3(0.0)
        w = wp.vec3(0.0)
    else:
        invalid[e] = 0
        q = q / qn
    base_pos[e] = p
    base_quat[e] = q
    lin_vel_b[e] = wp.quat_rotate_inv(q, v)
    ang_vel_b[e] = wp.quat_rotate_inv(q, w)
    proj_gravity[e] = wp.quat_rotate_inv(q, wp.vec3(0.0, 0.0, -1.0))


@wp.kernel
def termination_kernel(
    contact_force: wp.array[wp.vec3],
    contact_rows: int,
    n_term: int,
    invalid: wp.array[wp.int32],
    max_episode_length: int,
    lin_vel_b: wp.array[wp.vec3],
    ang_vel_b: wp.array[wp.vec3],
    proj_gravity: wp.array[wp.vec3],
    base_pos: wp.array[wp.vec3],
    ground_z: wp.array[float],
    max_lin_vel: float,  # <= 0: rule off (same for the next three)
    max_ang_vel: float,
    max_tilt: float,
    min_base_height: float,
    episode_length: wp.array[wp.int32],
    terminated: wp.array[wp.int32],
    time_outs: wp.array[float],
    dones: wp.array[float],
    done_mask: wp.array[wp.bool],
    world_mask: wp.array[wp.bool],
    counts: wp.array[wp.int32],  # [contact terminations, time-outs, non-finite resets]
):
    e = wp.tid()
    n = episode_length[e] + 1
    episode_length[e] = n
    term = int(0)
    for k in range(n_term):
        if wp.length(contact_force[e * contact_rows + k]) > 1.0:
            term = 1
    # state rules (the PBRS humanoid's check_termination)
    if max_lin_vel > 0.0 and wp.length(lin_vel_b[e]) > max_lin_vel:
        term = 1
    if max_ang_vel > 0.0 and wp.length(ang_vel_b[e]) > max_ang_vel:
        term = 1
    g = proj_gravity[e]
    if max_tilt > 0.0 and (wp.abs(g[0]) > max_tilt or wp.abs(g[1]) > max_tilt):
        term = 1
    if min_base_height > 0.0 and base_pos[e][2] - ground_z[e] < min_base_height:
        term = 1
    out = int(0)
    if n > max_episode_length:
        out = 1
    bad = invalid[e]
    if bad != 0:
        term = 0
        out = 0
    terminated[e] = term
    time_outs[e] = float(out)
    done = term != 0 or out != 0 or bad != 0
    dones[e] = wp.where(done, 1.0, 0.0)
    done_mask[e] = done
    world_mask[e] = done
    if term != 0:
        wp.atomic_add(counts, 0, 1)
    if out != 0:
        wp.atomic_add(counts, 1, 1)
    if bad != 0:
        wp.atomic_add(counts, 2, 1)


@wp.kernel
def reset_kernel(
    done_mask: wp.array[wp.bool],
    seed: int,
    env_origins: wp.array[wp.vec3],
    init_pos: wp.vec3,
    init_rot: wp.quat,
    xy_range: float,
    vel_range: float,
    scale_lo: float,
    scale_hi: float,
    default_pos: wp.array[float],
    pos_lower: wp.array[float],
    pos_upper: wp.array[float],
    q_index: wp.array[wp.int32],
    coords_per_env: int,
    dofs_per_env: int,
    joint_q: wp.array[float],
    joint_qd: wp.array[float],
    joint_f: wp.array[float],
    last_actions: wp.array2d[float],
    last_qd: wp.array2d[float],
    feet_air_time: wp.array2d[float],
    last_contacts: wp.array2d[wp.int32],
    episode_length: wp.array[wp.int32],
    episode_sums: wp.array2d[float],
    pb_valid: wp.array[wp.int32],
):
    e = wp.tid()
    if not done_mask[e]:
        return
    pb_valid[e] = 0  # no previous potential: the PBRS terms are 0 on the next step
    rng = wp.rand_init(seed, e)
    qb = e * coords_per_env
    db = e * dofs_per_env
    o = env_origins[e]
    joint_q[qb + 0] = o[0] + init_pos[0] + xy_range * (2.0 * wp.randf(rng) - 1.0)
    joint_q[qb + 1] = o[1] + init_pos[1] + xy_range * (2.0 * wp.randf(rng) - 1.0)
    joint_q[qb + 2] = o[2] + init_pos[2]
    joint_q[qb + 3] = init_rot[0]
    joint_q[qb + 4] = init_rot[1]
    joint_q[qb + 5] = init_rot[2]
    joint_q[qb + 6] = init_rot[3]
    for i in range(dofs_per_env):
        joint_qd[db + i] = 0.0
        joint_f[db + i] = 0.0
    for i in range(6):
        joint_qd[db + i] = vel_range * (2.0 * wp.randf(rng) - 1.0)
    for j in range(q_index.shape[0]):
        # q_default x U(lo, hi) (legged_gym), kept inside the joint limits: a start beyond a limit
        # makes the limit constraint kick the robot
        q = default_pos[j] * wp.randf(rng, scale_lo, scale_hi)
        joint_q[qb + q_index[j]] = wp.clamp(q, pos_lower[j], pos_upper[j])
        last_actions[e, j] = 0.0
        last_qd[e, j] = 0.0
    for f in range(feet_air_time.shape[1]):
        feet_air_time[e, f] = 0.0
        last_contacts[e, f] = 0
    episode_length[e] = 0
    for t in range(episode_sums.shape[1]):
        episode_sums[e, t] = 0.0


@wp.kernel
def push_kernel(seed: int, max_vel: float, dofs_per_env: int, joint_qd: wp.array[float]):
    e = wp.tid()
    rng = wp.rand_init(seed, e)
    joint_qd[e * dofs_per_env + 0] = max_vel * (2.0 * wp.randf(rng) - 1.0)
    joint_qd[e * dofs_per_env + 1] = max_vel * (2.0 * wp.randf(rng) - 1.0)
