"""Reward terms (legged_gym definitions) as Warp functions, summed by one kernel per env.

Each term is a `@wp.func` returning its unweighted value; `reward_kernel` multiplies it by its
weight (config weight x policy dt) and skips the term entirely when that weight is 0. The total
is clipped at 0 when `only_positive_rewards` is set; the termination term is added after the clip.
Adding a term: one `@wp.func`, one name in `REWARD_TERMS`, one branch, one config field.

Potential-based shaping terms (Jeon et al. 2023, "Benchmarking Potential Based Rewards for Learning
Humanoid Locomotion"): ori_pb, base_height_pb, joint_reg_pb = (phi(s') - phi(s)) / dt with dt the
policy dt, so that weight x dt x term = weight x (phi(s') - phi(s)). s is the state the previous step
ended in (kept per env in `pb_prev`), s' the current one. The term is 0 on the first step after a
reset (`pb_valid` = 0, set by the reset kernel) and on a done step (the reference's `~reset_buf` mask).
With sigma = rewards.pbrs_sigma (0.5) and g the projected gravity:
  phi_ori   = exp(-(g_x^2 + g_y^2) / sigma)
  phi_h     = exp(-((h - h_target) * s_h)^2 / sigma), h = base z - ground z,
              h_target = rewards.base_height_target (0.62 m), s_h = rewards.pbrs_base_height_scale (1/0.6565)
  phi_joint = (exp(-q0^2/sigma) + exp(-q5^2/sigma) + exp(-(q1 - q6)^2/sigma) + exp(-(q2 + q7)^2/sigma)) / 4
              with the MIT Humanoid's joint order (left then right: hip_yaw, hip_abad, hip_pitch, knee,
              ankle): both hip yaws at 0, abad q_l - q_r and pitch q_l + q_r at 0, the index and sign
              choice of the reference's `_reward_joint_regularization` (0 for robots with < 8 joints).
The previous potentials are updated whenever a PBRS weight is non-zero.
"""

from __future__ import annotations

import warp as wp

# Order = column order of the per-term buffers and of the weight array.
REWARD_TERMS: tuple[str, ...] = (
    "tracking_lin_vel",
    "tracking_ang_vel",
    "lin_vel_z",
    "ang_vel_xy",
    "orientation",
    "torques",
    "dof_vel",
    "dof_acc",
    "base_height",
    "feet_air_time",
    "collision",
    "action_rate",
    "termination",
    "stand_still",
    "feet_stumble",
    "dof_pos_limits",
    "dof_vel_limits",
    "torque_limits",
    "feet_contact_forces",
    "no_fly",
    "ori_pb",
    "base_height_pb",
    "joint_reg_pb",
)
_IDX = {name: i for i, name in enumerate(REWARD_TERMS)}
T_TRACK_LIN = wp.constant(_IDX["tracking_lin_vel"])
T_TRACK_ANG = wp.constant(_IDX["tracking_ang_vel"])
T_LIN_VEL_Z = wp.constant(_IDX["lin_vel_z"])
T_ANG_VEL_XY = wp.constant(_IDX["ang_vel_xy"])
T_ORIENTATION = wp.constant(_IDX["orientation"])
T_TORQUES = wp.constant(_IDX["torques"])
T_DOF_VEL = wp.constant(_IDX["dof_vel"])
T_DOF_ACC = wp.constant(_IDX["dof_acc"])
T_BASE_HEIGHT = wp.constant(_IDX["base_height"])
T_AIR_TIME = wp.constant(_IDX["feet_air_time"])
T_COLLISION = wp.constant(_IDX["collision"])
T_ACTION_RATE = wp.constant(_IDX["action_rate"])
T_TERMINATION = wp.constant(_IDX["termination"])
T_STAND_STILL = wp.constant(_IDX["stand_still"])
T_STUMBLE = wp.constant(_IDX["feet_stumble"])
T_DOF_POS_LIMITS = wp.constant(_IDX["dof_pos_limits"])
T_DOF_VEL_LIMITS = wp.constant(_IDX["dof_vel_limits"])
T_TORQUE_LIMITS = wp.constant(_IDX["torque_limits"])
T_FEET_FORCES = wp.constant(_IDX["feet_contact_forces"])
T_NO_FLY = wp.constant(_IDX["no_fly"])
T_ORI_PB = wp.constant(_IDX["ori_pb"])
T_BASE_HEIGHT_PB = wp.constant(_IDX["base_height_pb"])
T_JOINT_REG_PB = wp.constant(_IDX["joint_reg_pb"])
NUM_TERMS = len(REWARD_TERMS)


@wp.func
def tracking_lin_vel(cmd_x: float, cmd_y: float, v: wp.vec3, sigma: float, normalized: int):
    ex = cmd_x - v[0]
    ey = cmd_y - v[1]
    if normalized != 0:
        ex = ex / (1.0 + wp.abs(cmd_x))
        ey = ey / (1.0 + wp.abs(cmd_y))
    return wp.exp(-(ex * ex + ey * ey) / sigma)


@wp.func
def tracking_ang_vel(cmd_yaw: float, w: wp.vec3, sigma: float):
    e = cmd_yaw - w[2]
    return wp.exp(-(e * e) / sigma)


@wp.func
def lin_vel_z(v: wp.vec3):
    return v[2] * v[2]


@wp.func
def ang_vel_xy(w: wp.vec3):
    return w[0] * w[0] + w[1] * w[1]


@wp.func
def orientation(g: wp.vec3):
    return g[0] * g[0] + g[1] * g[1]


@wp.func
def base_height(base_z: float, ground_z: float, target: float):
    d = base_z - ground_z - target
    return d * d


@wp.func
def phi_orientation(g: wp.vec3, sigma: float):
    return wp.exp(-(g[0] * g[0] + g[1] * g[1]) / sigma)


@wp.func
def phi_base_height(base_z: float, ground_z: float, target: float, scale: float, sigma: float):
    d = (base_z - ground_z - target) * scale
    return wp.exp(-(d * d) / sigma)


@wp.func
def sqrdexp(x: float, sigma: float):
    return wp.exp(-(x * x) / sigma)


@wp.func
def phi_joint_reg(joint_q: wp.array[float], q_index: wp.array[wp.int32], qb: int, sigma: float):
    if q_index.shape[0] < 8:
        return 0.0
    q0 = joint_q[qb + q_index[0]]
    q1 = joint_q[qb + q_index[1]]
    q2 = joint_q[qb + q_index[2]]
    q5 = joint_q[qb + q_index[5]]
    q6 = joint_q[qb + q_index[6]]
    q7 = joint_q[qb + q_index[7]]
    s = sqrdexp(q0, sigma) + sqrdexp(q5, sigma) + sqrdexp(q1 - q6, sigma) + sqrdexp(q2 + q7, sigma)
    return 0.25 * s


@wp.func
def potential_difference(phi: float, phi_prev: float, valid: int, done: float, dt: float):
    # (phi(s') - phi(s)) / dt; 0 without a valid previous potential and on a done step
    r = float(0.0)
    if valid != 0 and done == 0.0:
        r = (phi - phi_prev) / dt
    return r


@wp.func
def soft_excess(x: float, limit: float):
    # amount by which |x| exceeds limit (0 inside)
    return wp.max(wp.abs(x) - limit, 0.0)


@wp.func
def dof_pos_excess(q: float, lower: float, upper: float):
    return wp.max(lower - q, 0.0) + wp.max(q - upper, 0.0)


@wp.kernel
def reward_kernel(
    weights: wp.array[float],  # (T,) config weight x policy dt
    lin_vel_b: wp.array[wp.vec3],
    ang_vel_b: wp.array[wp.vec3],
    proj_gravity: wp.array[wp.vec3],
    base_pos: wp.array[wp.vec3],
    ground_z: wp.array[float],  # terrain height under the base (mean of the scan; 0 on a plane)
    commands: wp.array2d[float],  # (N, 4) vx, vy, yaw rate, heading
    joint_q: wp.array[float],
    joint_qd: wp.array[float],
    q_index: wp.array[wp.int32],
    qd_index: wp.array[wp.int32],
    coords_per_env: int,
    dofs_per_env: int,
    default_pos: wp.array[float],
    soft_lower: wp.array[float],
    soft_upper: wp.array[float],
    soft_vel_limit: wp.array[float],
    soft_torque_limit: wp.array[float],
    torques: wp.array2d[float],
    actions: wp.array2d[float],
    last_actions: wp.array2d[float],
    last_qd: wp.array2d[float],
    contact_force: wp.array[wp.vec3],  # (N * rows,) rows = [termination, penalized, feet] bodies
    contact_rows: int,
    n_term: int,
    n_pen: int,
    n_feet: int,
    terminated: wp.array[wp.int32],  # contact termination (not time-out)
    invalid: wp.array[wp.int32],  # non-finite state: no reward, nothing accumulated
    dones: wp.array[float],  # this step ends the episode (PBRS terms masked)
    feet_air_time: wp.array2d[float],
    last_contacts: wp.array2d[wp.int32],
    sigma: float,
    lin_vel_normalized: int,
    height_target: float,
    max_contact_force: float,
    air_time_target: float,
    pb_sigma: float,
    pb_height_scale: float,
    dt: float,
    only_positive: int,
    # outputs
    reward: wp.array[float],
    term_values: wp.array2d[float],
    episode_sums: wp.array2d[float],
    pb_prev: wp.array2d[float],  # (N, 3) previous potentials [ori, base height, joint reg]; updated
    pb_valid: wp.array[wp.int32],
):
    e = wp.tid()
    if invalid[e] != 0:
        reward[e] = 0.0
        for t in range(NUM_TERMS):
            term_values[e, t] = 0.0
        pb_valid[e] = 0
        return

    v = lin_vel_b[e]
    w = ang_vel_b[e]
    cx = commands[e, 0]
    cy = commands[e, 1]
    cyaw = commands[e, 2]
    cmd_xy = wp.sqrt(cx * cx + cy * cy)
    na = q_index.shape[0]
    qb = e * coords_per_env
    qdb = e * dofs_per_env
    row0 = e * contact_rows

    # contact state update runs whatever the weights: feet air time is stateful
    air = float(0.0)
    for f in range(n_feet):
        force = contact_force[row0 + n_term + n_pen + f]
        contact = int(0)
        if force[2] > 1.0:
            contact = 1
        filt = contact
        if last_contacts[e, f] != 0:
            filt = 1
        last_contacts[e, f] = contact
        t_air = feet_air_time[e, f]
        first = t_air > 0.0 and filt != 0  # first contact after a swing
        t_air += dt
        if first:
            air += t_air - air_time_target
        if filt != 0:
            t_air = 0.0
        feet_air_time[e, f] = t_air
    if cmd_xy <= 0.1:
        air = 0.0

    vals = wp.vector(dtype=float, length=NUM_TERMS)
    if weights[T_TRACK_LIN] != 0.0:
        vals[T_TRACK_LIN] = tracking_lin_vel(cx, cy, v, sigma, lin_vel_normalized)
    if weights[T_TRACK_ANG] != 0.0:
        vals[T_TRACK_ANG] = tracking_ang_vel(cyaw, w, sigma)
    if weights[T_LIN_VEL_Z] != 0.0:
        vals[T_LIN_VEL_Z] = lin_vel_z(v)
    if weights[T_ANG_VEL_XY] != 0.0:
        vals[T_ANG_VEL_XY] = ang_vel_xy(w)
    if weights[T_ORIENTATION] != 0.0:
        vals[T_ORIENTATION] = orientation(proj_gravity[e])
    if weights[T_BASE_HEIGHT] != 0.0:
        vals[T_BASE_HEIGHT] = base_height(base_pos[e][2], ground_z[e], height_target)
    if weights[T_AIR_TIME] != 0.0:
        vals[T_AIR_TIME] = air
    if weights[T_COLLISION] != 0.0:
        c = float(0.0)
        for k in range(n_pen):
            if wp.length(contact_force[row0 + n_term + k]) > 0.1:
                c += 1.0
        vals[T_COLLISION] = c
    if weights[T_TERMINATION] != 0.0:
        vals[T_TERMINATION] = float(terminated[e])
    if weights[T_STUMBLE] != 0.0:
        s = float(0.0)
        for f in range(n_feet):
            force = contact_force[row0 + n_term + n_pen + f]
            if wp.sqrt(force[0] * force[0] + force[1] * force[1]) > 5.0 * wp.abs(force[2]):
                s = 1.0
        vals[T_STUMBLE] = s
    if weights[T_FEET_FORCES] != 0.0:
        s = float(0.0)
        for f in range(n_feet):
            s += wp.max(wp.length(contact_force[row0 + n_term + n_pen + f]) - max_contact_force, 0.0)
        vals[T_FEET_FORCES] = s
    if weights[T_NO_FLY] != 0.0:
        # legged_gym's Cassie term: 1 when exactly one foot touches the ground
        touching = int(0)
        for f in range(n_feet):
            if contact_force[row0 + n_term + n_pen + f][2] > 0.1:
                touching += 1
        if touching == 1:
            vals[T_NO_FLY] = 1.0
    if weights[T_ORI_PB] != 0.0 or weights[T_BASE_HEIGHT_PB] != 0.0 or weights[T_JOINT_REG_PB] != 0.0:
        valid = pb_valid[e]
        done = dones[e]
        phi = phi_orientation(proj_gravity[e], pb_sigma)
        vals[T_ORI_PB] = potential_difference(phi, pb_prev[e, 0], valid, done, dt)
        pb_prev[e, 0] = phi
        phi = phi_base_height(base_pos[e][2], ground_z[e], height_target, pb_height_scale, pb_sigma)
        vals[T_BASE_HEIGHT_PB] = potential_difference(phi, pb_prev[e, 1], valid, done, dt)
        pb_prev[e, 1] = phi
        phi = phi_joint_reg(joint_q, q_index, qb, pb_sigma)
        vals[T_JOINT_REG_PB] = potential_difference(phi, pb_prev[e, 2], valid, done, dt)
        pb_prev[e, 2] = phi
        pb_valid[e] = 1

    # per-joint sums
    torq = float(0.0)
    dvel = float(0.0)
    dacc = float(0.0)
    arate = float(0.0)
    still = float(0.0)
    plim = float(0.0)
    vlim = float(0.0)
    tlim = float(0.0)
    for j in range(na):
        q = joint_q[qb + q_index[j]]
        qd = joint_qd[qdb + qd_index[j]]
        tau = torques[e, j]
        torq += tau * tau
        dvel += qd * qd
        acc = (last_qd[e, j] - qd) / dt
        dacc += acc * acc
        da = last_actions[e, j] - actions[e, j]
        arate += da * da
        still += wp.abs(q - default_pos[j])
        plim += dof_pos_excess(q, soft_lower[j], soft_upper[j])
        vlim += wp.min(soft_excess(qd, soft_vel_limit[j]), 1.0)
        tlim += soft_excess(tau, soft_torque_limit[j])
        last_qd[e, j] = qd
        last_actions[e, j] = actions[e, j]
    if cmd_xy >= 0.1:
        still = 0.0
    vals[T_TORQUES] = torq
    vals[T_DOF_VEL] = dvel
    vals[T_DOF_ACC] = dacc
    vals[T_ACTION_RATE] = arate
    vals[T_STAND_STILL] = still
    vals[T_DOF_POS_LIMITS] = plim
    vals[T_DOF_VEL_LIMITS] = vlim
    vals[T_TORQUE_LIMITS] = tlim

    total = float(0.0)
    for t in range(NUM_TERMS):
        r = weights[t] * vals[t]
        if weights[t] == 0.0:
            r = 0.0  # disabled terms contribute exactly 0 (not 0 * inf)
        term_values[e, t] = r
        episode_sums[e, t] = episode_sums[e, t] + r
        if t != T_TERMINATION:
            total += r
    if only_positive != 0:
        total = wp.max(total, 0.0)
    reward[e] = total + term_values[e, T_TERMINATION]
