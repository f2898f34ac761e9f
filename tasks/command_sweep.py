"""Command-response table of a trained policy: per fixed command [vx, vy, yaw rate], the body-frame
velocities the deterministic policy reaches and its tracking terms.

Training logs one tracking mean over the whole command distribution, so a policy that tracks some
directions and stands for the others can log a respectable number (the A1-flat MLP of 2026-12-13
tracked v_x = v_y = -0.8 within 0.05 m/s and stood still at +0.8). This shows it command by command.

`command_noise` = sigma is the paper's robustness test: Gaussian noise N(0, sigma^2) in command units (m/s,
rad/s), drawn afresh every step, on the commands the policy observes, while the env (and so the tracking
terms) keeps the true command.

The `mirror_gap` column says how left-right symmetric the policy is where it walks: over the measured steps,
sum |mu(M o) - M mu(o)|^2 / sum |mu(o)|^2 for the observations o it visits, M the task's mirror
(tasks/symmetry.py); 0 for a perfectly symmetric policy. A policy that turns one way faster than the other
(Cassie's spiking students, docs/benchmarks.md 2026-12-22) shows whether its actions or only its gait are
one-sided. It is left out ("-") for tasks or actors the mirror does not cover.
"""

from __future__ import annotations

import dataclasses

import torch
import warp as wp

from .play import build_actor, deterministic_task_cfg


@dataclasses.dataclass(frozen=True)
class CommandResponse:
    command: tuple[float, float, float]
    vx: float  # mean measured body-frame velocities over the steps after settling, all envs
    vy: float
    yaw_rate: float
    tracking_lin_vel: float  # mean per-step reward term before its weight (max 1), as training computes it
    tracking_ang_vel: float
    resets: int  # episodes that ended during the run (falls, time-outs)
    mirror_gap: float | None = None  # relative squared gap between the actions on mirrored observations and
    # the mirrored actions (module docstring); None where the task has no mirror


def check_sweep(commands: list[list[float]], steps: int, settle_steps: int, command_noise: float = 0.0) -> None:
    """ValueError unless `commands` is a non-empty list of [vx, vy, yaw_rate], 0 <= settle_steps < steps and
    command_noise >= 0."""
    if not commands or any(len(c) != 3 for c in commands):
        raise ValueError(f"sweep must be a non-empty list of [vx, vy, yaw_rate], got {commands}")
    if not 0 <= settle_steps < steps:
        raise ValueError(f"settle_steps must be in [0, steps), got {settle_steps} with steps={steps}")
    if not command_noise >= 0.0:
        raise ValueError(f"command_noise must be >= 0, got {command_noise}")


def command_columns(env) -> tuple[int, torch.Tensor]:
    """(first column, per-component scale) of the commands [vx, vy, yaw rate] in the env's policy observation."""
    from .observations import command_columns as columns  # noqa: PLC0415

    start, scales = columns(env.cfg, env.num_actions, env.num_heights, env.n_feet)
    return start, torch.tensor(scales, device=env.torch_device)


def with_command_noise(obs, columns: tuple[int, torch.Tensor], sigma: float, gen: torch.Generator):
    """A copy of the observations whose policy group sees the commands with N(0, sigma^2) noise added."""
    start, scales = columns
    noisy = obs.clone()
    noise = torch.randn(noisy["policy"].shape[0], 3, generator=gen, device=scales.device) * sigma
    noisy["policy"][:, start:start + 3] += noise * scales
    return noisy


def observation_mirror_or_none(env, obs):
    """The env's left-right mirror if it covers these observations (every task with asset.mirror_flip_joints,
    every actor without extra observation groups), else None."""
    from .symmetry import observation_mirror  # noqa: PLC0415

    try:
        mirror = observation_mirror(env)
        mirror.observations(obs)
    except ValueError:
        return None
    return mirror


def command_response(train, task, state_dict: dict, commands: list[list[float]], num_envs: int, steps: int,
                     settle_steps: int, device: str, command_noise: float = 0.0,
                     seed: int = 0, terrain_level: int | None = None) -> list[CommandResponse]:
    """Roll the deterministic policy out under each command in turn (a fresh env per command, its robots held
    on `terrain_level` if given), the policy seeing the commands with `command_noise` (std, command units) of
    Gaussian noise, reproducible from `seed`."""
    from .env import LocomotionEnv  # noqa: PLC0415

    check_sweep(commands, steps, settle_steps, command_noise)
    rows = []
    for command in commands:
        env = LocomotionEnv(deterministic_task_cfg(task, num_envs, command), device=device)
        if terrain_level is not None:
            env.hold_terrain_level(terrain_level)
        actor = build_actor(train, env, state_dict)
        lin_vel, ang_vel = wp.to_torch(env.lin_vel_b), wp.to_torch(env.ang_vel_b)
        sums = torch.zeros(5, device=env.device)  # vx, vy, yaw rate, tracking lin, tracking ang
        gap = torch.zeros(2, device=env.device)  # sum |mu(M o) - M mu(o)|^2, sum |mu(o)|^2
        resets = torch.zeros((), device=env.device, dtype=torch.int64)
        columns = command_columns(env)
        gen = torch.Generator(device=env.torch_device).manual_seed(int(seed))
        obs = env.get_observations()
        mirror = observation_mirror_or_none(env, obs)
        with torch.no_grad():
            for k in range(steps):
                seen = with_command_noise(obs, columns, command_noise, gen) if command_noise > 0 else obs
                actions = actor(seen)
                if mirror is not None and k >= settle_steps:  # before the step: the env overwrites obs in place
                    mirrored = actor(mirror.observations(seen))
                    gap += torch.stack([(mirrored - mirror.actions(actions)).square().sum(), actions.square().sum()])
                obs, _, dones, _ = env.step(actions)
                resets += dones.sum().to(torch.int64)
                if k < settle_steps:
                    continue
                sums += torch.stack([lin_vel[:, 0].mean(), lin_vel[:, 1].mean(), ang_vel[:, 2].mean(),
                                     env.unweighted_term("tracking_lin_vel").mean(),
                                     env.unweighted_term("tracking_ang_vel").mean()])
        means = (sums / (steps - settle_steps)).tolist()
        mirror_gap = float(gap[0] / gap[1].clamp_min(1e-12)) if mirror is not None else None
        rows.append(CommandResponse(tuple(float(c) for c in command), *means, int(resets), mirror_gap))
    return rows


def format_table(rows: list[CommandResponse]) -> str:
    lines = ["command [vx, vy, yaw]      measured vx     vy    yaw   tracking_lin_vel  tracking_ang_vel  resets"
             "  mirror_gap"]
    for r in rows:
        cmd = "[" + ", ".join(f"{c:+.2f}" for c in r.command) + "]"
        gap = "-" if r.mirror_gap is None else f"{r.mirror_gap:.3f}"
        lines.append(f"{cmd:26s} {r.vx:+10.2f} {r.vy:+6.2f} {r.yaw_rate:+6.2f} {r.tracking_lin_vel:18.3f}"
                     f" {r.tracking_ang_vel:17.3f} {r.resets:7d} {gap:>11s}")
    return "\n".join(lines)
