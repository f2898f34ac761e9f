"""Velocity commands: [v_x, v_y, yaw rate, heading] per env (legged_gym).

Resampled on reset and every `resampling_time`; a linear command with |v_xy| <= threshold is
zeroed. In heading mode the yaw-rate command follows the heading error every policy step.
"""

from __future__ import annotations

import warp as wp


@wp.func
def wrap_to_pi(a: float):
    return wp.atan2(wp.sin(a), wp.cos(a))


@wp.kernel
def command_kernel(
    resample_mask: wp.array[wp.bool],  # reset this step (always resample)
    episode_length: wp.array[wp.int32],
    resample_steps: int,
    base_quat: wp.array[wp.quat],
    range_x: wp.vec2,
    range_y: wp.vec2,
    range_yaw: wp.vec2,
    range_heading: wp.vec2,
    small_threshold: float,
    heading_mode: int,
    heading_stiffness: float,
    seed: int,
    commands: wp.array2d[float],
):
    e = wp.tid()
    resample = resample_mask[e]
    if resample_steps > 0 and episode_length[e] % resample_steps == 0:
        resample = True
    if resample:
        # wp.randf advances `rng` in place only here in the kernel: a wp.func gets a copy of the state, so
        # drawing through one would give every component the same number (v_x = v_y, heading tied to v_x)
        rng = wp.rand_init(seed, e)
        cx = wp.randf(rng, range_x[0], range_x[1])
        cy = wp.randf(rng, range_y[0], range_y[1])
        if wp.sqrt(cx * cx + cy * cy) <= small_threshold:
            cx = 0.0
            cy = 0.0
        commands[e, 0] = cx
        commands[e, 1] = cy
        if heading_mode != 0:
            commands[e, 3] = wp.randf(rng, range_heading[0], range_heading[1])
        else:
            commands[e, 2] = wp.randf(rng, range_yaw[0], range_yaw[1])
    if heading_mode != 0:
        fwd = wp.quat_rotate(base_quat[e], wp.vec3(1.0, 0.0, 0.0))
        heading = wp.atan2(fwd[1], fwd[0])
        yaw = heading_stiffness * wrap_to_pi(commands[e, 3] - heading)
        commands[e, 2] = wp.clamp(yaw, range_yaw[0], range_yaw[1])
