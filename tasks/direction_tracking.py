"""Tracking by command direction, logged every iteration: `Tracking/lin_vel_forward|left|backward|right` and
`Tracking/ang_vel_in_place`.

Training's `Episode_Reward/tracking_lin_vel` is one mean over the whole command distribution, so a policy that
walks three directions and steps in place for the fourth logs a respectable figure (the A1-rough MLP of
2026-12-15: 0.61, and it never walked straight forward). These split the per-step tracking terms (before their
weights, in [0, 1]) by the direction of the commanded body-frame velocity: forward within 45 degrees of +x, then
left, backward, right; and the yaw term over the steps whose command is to turn on the spot. Each entry is a
(2,) device tensor [sum, steps] that `EpisodeStats` sums over the iteration and divides once, at its one host
sync.
"""

from __future__ import annotations

import math

import torch

LIN_VEL_BINS = ("forward", "left", "backward", "right")
MOVING = 0.1  # |v_xy| command (m/s) above which a step counts for a direction
TURNING = 0.2  # |yaw rate| command (rad/s) above which a standing command counts as a turn on the spot
PREFIX = "Tracking/"


def direction_tracking(commands: torch.Tensor, lin_term: torch.Tensor, ang_term: torch.Tensor | None
                       ) -> dict[str, torch.Tensor]:
    """{"Tracking/lin_vel_<direction>": [sum, steps], "Tracking/ang_vel_in_place": [sum, steps]} of one step;
    `commands` (N, 3) [vx, vy, yaw rate], `lin_term` / `ang_term` (N,) the unweighted tracking terms (ang_term
    None where the task does not compute it)."""
    speed = torch.linalg.vector_norm(commands[:, :2], dim=1)
    moving = (speed > MOVING).to(lin_term.dtype)
    angle = torch.atan2(commands[:, 1], commands[:, 0])
    sector = torch.remainder(torch.round(angle / (math.pi / 2)), 4).to(torch.int64)
    sums = torch.zeros(4, device=commands.device, dtype=lin_term.dtype).index_add_(0, sector, lin_term * moving)
    steps = torch.zeros_like(sums).index_add_(0, sector, moving)
    out = {f"{PREFIX}lin_vel_{name}": torch.stack([sums[i], steps[i]]) for i, name in enumerate(LIN_VEL_BINS)}
    if ang_term is not None:
        turning = ((speed <= MOVING) & (commands[:, 2].abs() > TURNING)).to(ang_term.dtype)
        out[f"{PREFIX}ang_vel_in_place"] = torch.stack([(ang_term * turning).sum(), turning.sum()])
    return out
