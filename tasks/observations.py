"""Observation layout (legged_gym) and the kernel that writes the policy and critic groups.

Policy row: [lin_vel_b*2 (3), ang_vel_b*0.25 (3), projected gravity (3), commands*(2, 2, 0.25) (3),
(q - q_default) (A), qd*0.05 (A), actions (A), heights (K, optional)]; 48 for the A1 on a plane,
235 with the 187-point scan. `observations.gait_clock` puts [sin, cos](2 pi phase) (2, noise-free; phase
as in the pbrs_humanoid layout below) after the actions. Uniform noise U(-1, 1) * noise_vec is added to the
policy row only.
Critic row: the same terms without noise, then privileged terms: friction, added base mass and
one contact flag per foot.

`observations.layout = "pbrs_humanoid"` (Jeon et al. 2023, MIT Humanoid; `pbrs_observation_kernel`):
[base z * base_z_scale (1), lin_vel_b (3), ang_vel_b (3), projected gravity (3), commands (3),
contact schedule (1), sin(2 pi phase), cos(2 pi phase) (2), q absolute (A), qd (A), foot contact
flags (F)], unscaled apart from base z; 38 for the humanoid (A = 10, F = 2). phase = frac(t / T) with
t = episode_length * policy dt (time since reset) and T = observations.gait_period (1 s as in the
reference, whose phase also advances by dt per step mod 1; it starts it at a random value, here
rsl-rl's random initial episode lengths do that). Contact schedule = sin(p) / (2 sqrt(sin(p)^2 +
eps^2)) + 1/2, p = 2 pi phase, eps = observations.contact_schedule_eps (0.2). Base z is the world z
of the base (the reference's root z; the height above ground on a plane). A foot is in contact when
its contact force z > 1 N. Noise amplitudes (x noise_level): base z noise.base_z * base_z_scale,
lin_vel, ang_vel, gravity, dof_pos, dof_vel, contact noise.contact; the critic row is the same
without noise plus the privileged terms.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .config import LocomotionCfg


def policy_layout(num_actions: int, num_heights: int, layout: str = "legged_gym",
                  num_feet: int = 2, gait_clock: bool = False) -> list[tuple[str, int]]:
    """(name, width) of each policy observation slice, in order."""
    a = num_actions
    if layout == "pbrs_humanoid":
        return [("base_z", 1), ("lin_vel", 3), ("ang_vel", 3), ("gravity", 3), ("commands", 3),
                ("contact_schedule", 1), ("phase", 2), ("dof_pos", a), ("dof_vel", a), ("contact", num_feet)]
    layout = [("lin_vel", 3), ("ang_vel", 3), ("gravity", 3), ("commands", 3), ("dof_pos", a), ("dof_vel", a)]
    layout.append(("actions", a))
    if gait_clock:
        layout.append(("phase", 2))
    if num_heights:
        layout.append(("heights", num_heights))
    return layout


def command_columns(cfg: LocomotionCfg, num_actions: int, num_heights: int,
                    num_feet: int) -> tuple[int, list[float]]:
    """(first column, scale per component) of the commands [vx, vy, yaw rate] in the policy row."""
    o = cfg.observations
    start = 0
    for name, width in policy_layout(num_actions, num_heights, o.layout, num_feet, o.gait_clock):
        if name == "commands":
            break
        start += width
    if o.layout == "pbrs_humanoid":
        return start, [1.0, 1.0, 1.0]
    return start, [o.scales.lin_vel, o.scales.lin_vel, o.scales.ang_vel]


def privileged_layout(num_feet: int) -> list[tuple[str, int]]:
    return [("friction", 1), ("added_mass", 1), ("foot_contact", num_feet)]


def noise_vector(cfg: LocomotionCfg, num_actions: int, num_heights: int, num_feet: int = 2) -> np.ndarray:
    """Per-element noise amplitude of the policy row (legged_gym `_get_noise_scale_vec`)."""
    ns, sc = cfg.noise.scales, cfg.observations.scales
    level = cfg.noise.noise_level if cfg.noise.add_noise else 0.0
    layout = cfg.observations.layout
    if layout == "pbrs_humanoid":
        per = {"base_z": ns.base_z * cfg.observations.base_z_scale, "lin_vel": ns.lin_vel, "ang_vel": ns.ang_vel,
               "gravity": ns.gravity, "commands": 0.0, "contact_schedule": 0.0, "phase": 0.0,
               "dof_pos": ns.dof_pos, "dof_vel": ns.dof_vel, "contact": ns.contact}
        parts = [np.full(w, per[name] * level, np.float32)
                 for name, w in policy_layout(num_actions, 0, layout, num_feet)]
        return np.concatenate(parts)
    per = {
        "lin_vel": ns.lin_vel * sc.lin_vel,
        "ang_vel": ns.ang_vel * sc.ang_vel,
        "gravity": ns.gravity,
        "commands": 0.0,
        "dof_pos": ns.dof_pos * sc.dof_pos,
        "dof_vel": ns.dof_vel * sc.dof_vel,
        "actions": 0.0,
        "phase": 0.0,
        "heights": ns.height_measurements * sc.height_measurements,
    }
    widths = policy_layout(num_actions, num_heights, gait_clock=cfg.observations.gait_clock)
    parts = [np.full(w, per[name] * level, np.float32) for name, w in widths]
    return np.concatenate(parts)


@wp.func
def gait_phase(episode_length: int, dt: float, period: float) -> float:
    """2 pi frac(t / period) of the time t = episode_length * dt since the env's reset."""
    t = float(episode_length) * dt
    return 2.0 * wp.pi * (t / period - wp.floor(t / period))


@wp.func
def foot_contact(contact_force: wp.array[wp.vec3], row: int) -> float:
    """1 when the foot's vertical contact force exceeds 1 N."""
    c = float(0.0)
    if contact_force[row][2] > 1.0:
        c = 1.0
    return c


@wp.func
def finish_rows(
    e: int,
    n_pol: int,
    rng: wp.uint32,
    noise_vec: wp.array[float],
    clip: float,
    privileged: int,
    friction: wp.array[float],
    added_mass: wp.array[float],
    contact_force: wp.array[wp.vec3],
    contact_rows: int,
    feet_row0: int,
    n_feet: int,
    policy: wp.array2d[float],
    critic: wp.array2d[float],
):
    """Shared by both layouts: the first n_pol critic entries (noise-free) become the noisy, clipped policy
    row and are clipped in place; the privileged terms (friction, added mass, foot contacts) follow."""
    state = rng
    for i in range(n_pol):
        x = critic[e, i]
        amp = noise_vec[i]
        y = x
        if amp != 0.0:
            y = x + (2.0 * wp.randf(state) - 1.0) * amp
        policy[e, i] = wp.clamp(y, -clip, clip)
        critic[e, i] = wp.clamp(x, -clip, clip)
    if privileged != 0:
        critic[e, n_pol] = friction[e]
        critic[e, n_pol + 1] = added_mass[e]
        for f in range(n_feet):
            critic[e, n_pol + 2 + f] = foot_contact(contact_force, e * contact_rows + feet_row0 + f)


@wp.kernel
def observation_kernel(
    lin_vel_b: wp.array[wp.vec3],
    ang_vel_b: wp.array[wp.vec3],
    proj_gravity: wp.array[wp.vec3],
    base_pos: wp.array[wp.vec3],
    commands: wp.array2d[float],
    joint_q: wp.array[float],
    joint_qd: wp.array[float],
    q_index: wp.array[wp.int32],
    qd_index: wp.array[wp.int32],
    coords_per_env: int,
    dofs_per_env: int,
    default_pos: wp.array[float],
    actions: wp.array2d[float],
    heights: wp.array2d[float],  # (N, K) terrain heights at the scan points; K may be 0
    num_heights: int,
    height_offset: float,
    episode_length: wp.array[wp.int32],
    dt: float,
    gait_period: float,
    gait_clock: int,
    scale_lin: float,
    scale_ang: float,
    scale_dof_pos: float,
    scale_dof_vel: float,
    scale_height: float,
    clip: float,
    noise_vec: wp.array[float],
    seed: int,
    friction: wp.array[float],
    added_mass: wp.array[float],
    contact_force: wp.array[wp.vec3],
    contact_rows: int,
    feet_row0: int,
    n_feet: int,
    privileged: int,
    # outputs
    policy: wp.array2d[float],
    critic: wp.array2d[float],
):
    e = wp.tid()
    rng = wp.rand_init(seed, e)
    na = q_index.shape[0]
    v = lin_vel_b[e]
    w = ang_vel_b[e]
    g = proj_gravity[e]
    k = int(0)
    for i in range(3):
        critic[e, k + i] = v[i] * scale_lin
        critic[e, k + 3 + i] = w[i] * scale_ang
        critic[e, k + 6 + i] = g[i]
    critic[e, 9] = commands[e, 0] * scale_lin
    critic[e, 10] = commands[e, 1] * scale_lin
    critic[e, 11] = commands[e, 2] * scale_ang
    k = 12
    qb = e * coords_per_env
    qdb = e * dofs_per_env
    for j in range(na):
        critic[e, k + j] = (joint_q[qb + q_index[j]] - default_pos[j]) * scale_dof_pos
        critic[e, k + na + j] = joint_qd[qdb + qd_index[j]] * scale_dof_vel
        critic[e, k + 2 * na + j] = actions[e, j]
    k = 12 + 3 * na
    if gait_clock != 0:
        p = gait_phase(episode_length[e], dt, gait_period)
        critic[e, k] = wp.sin(p)
        critic[e, k + 1] = wp.cos(p)
        k += 2
    bz = base_pos[e][2]
    for h in range(num_heights):
        critic[e, k + h] = wp.clamp(bz - height_offset - heights[e, h], -1.0, 1.0) * scale_height
    n_pol = k + num_heights
    # noisy, clipped policy copy; clip the critic too
    finish_rows(e, n_pol, rng, noise_vec, clip, privileged, friction, added_mass, contact_force, contact_rows,
                feet_row0, n_feet, policy, critic)


@wp.kernel
def pbrs_observation_kernel(
    lin_vel_b: wp.array[wp.vec3],
    ang_vel_b: wp.array[wp.vec3],
    proj_gravity: wp.array[wp.vec3],
    base_pos: wp.array[wp.vec3],
    commands: wp.array2d[float],
    joint_q: wp.array[float],
    joint_qd: wp.array[float],
    q_index: wp.array[wp.int32],
    qd_index: wp.array[wp.int32],
    coords_per_env: int,
    dofs_per_env: int,
    episode_length: wp.array[wp.int32],
    dt: float,
    gait_period: float,
    eps: float,
    scale_base_z: float,
    clip: float,
    noise_vec: wp.array[float],
    seed: int,
    friction: wp.array[float],
    added_mass: wp.array[float],
    contact_force: wp.array[wp.vec3],
    contact_rows: int,
    feet_row0: int,
    n_feet: int,
    privileged: int,
    # outputs
    policy: wp.array2d[float],
    critic: wp.array2d[float],
):
    e = wp.tid()
    rng = wp.rand_init(seed, e)
    na = q_index.shape[0]
    v = lin_vel_b[e]
    w = ang_vel_b[e]
    g = proj_gravity[e]
    critic[e, 0] = base_pos[e][2] * scale_base_z
    for i in range(3):
        critic[e, 1 + i] = v[i]
        critic[e, 4 + i] = w[i]
        critic[e, 7 + i] = g[i]
        critic[e, 10 + i] = commands[e, i]
    p = gait_phase(episode_length[e], dt, gait_period)
    sp = wp.sin(p)
    critic[e, 13] = sp / (2.0 * wp.sqrt(sp * sp + eps * eps)) + 0.5
    critic[e, 14] = sp
    critic[e, 15] = wp.cos(p)
    qb = e * coords_per_env
    qdb = e * dofs_per_env
    for j in range(na):
        critic[e, 16 + j] = joint_q[qb + q_index[j]]
        critic[e, 16 + na + j] = joint_qd[qdb + qd_index[j]]
    k = 16 + 2 * na
    for f in range(n_feet):
        critic[e, k + f] = foot_contact(contact_force, e * contact_rows + feet_row0 + f)
    n_pol = k + n_feet
    finish_rows(e, n_pol, rng, noise_vec, clip, privileged, friction, added_mass, contact_force, contact_rows,
                feet_row0, n_feet, policy, critic)
