"""Can a PopSAN represent a trained policy? `python tools/profile.py distill checkpoint=<teacher run or file>
[num_envs=64 steps=400 noisy_steps=300 noise=0.3 epochs=30 lr=1e-3 batch=512 timesteps=5
obs_normalization=false backend=auto device=cpu]`.

Why: on A1 flat the PopSAN trained with PPO plateaus far below the MLP (docs/benchmarks.md). This probe
separates what the spiking actor can express from what PPO makes of it: it rolls the teacher (any trained
checkpoint, usually the MLP) out deterministically and with Gaussian action noise (states off its own
path, DAgger-like), regresses a fresh PopSAN of the run's sizes and encoder onto the teacher's actions
(MSE, Adam), and rolls both out. Printed: the student's R^2 on held-out samples and, for teacher and
student, the per-step tracking_lin_vel term (exp(-|v_xy - cmd_xy|^2 / sigma), in [0, 1]) and the resets.
"""

from __future__ import annotations

import time

import torch

from . import checkpoint
from .benchmark import parse_options

OPTIONS = {"checkpoint": None, "num_envs": 64, "steps": 400, "noisy_steps": 300, "noise": 0.3, "epochs": 30,
           "lr": 1e-3, "batch": 512, "timesteps": 5, "obs_normalization": False, "backend": "auto",
           "device": "cpu", "seed": 0}


def rollout(env, policy, steps: int, collect: bool = False, noise: float = 0.0, skip: int = 50):
    """Steps the env with `policy` (plus Gaussian noise); returns (mean per-step tracking term after `skip`
    steps, resets, and with `collect` the (observations, noise-free policy actions) it saw)."""
    try:
        env.unweighted_term("tracking_lin_vel")
    except ValueError:
        raise SystemExit("distill: the task has no tracking_lin_vel reward to measure") from None
    obs_seen, actions_seen, tracked, resets = [], [], [], 0
    env.reset()
    obs = env.get_observations()
    with torch.inference_mode():
        for k in range(steps):
            actions = policy(obs)
            if collect:
                obs_seen.append(obs["policy"].clone())
                actions_seen.append(actions.clone())
            if noise > 0.0:
                actions = actions + noise * torch.randn_like(actions)
            obs, _, done, _ = env.step(actions)
            resets += int(done.sum())
            if k >= min(skip, steps // 2):  # past the stand-up after the reset
                tracked.append(env.unweighted_term("tracking_lin_vel").mean())
    mean = float(torch.stack(tracked).mean()) if tracked else float("nan")
    data = (torch.cat(obs_seen), torch.cat(actions_seen)) if collect else None
    return mean, resets, data


class Student(torch.nn.Module):
    """A PopSAN on the policy observations (optionally standardised by the dataset's mean and std)."""

    def __init__(self, popsan, mean: torch.Tensor | None, std: torch.Tensor | None):
        super().__init__()
        self.popsan = popsan
        self.register_buffer("mean", mean)
        self.register_buffer("std", std)

    def forward(self, obs):
        x = obs["policy"] if hasattr(obs, "keys") else obs
        if self.mean is not None:
            x = (x - self.mean) / self.std
        return self.popsan(x)


def fit(student, x: torch.Tensor, y: torch.Tensor, epochs: int, lr: float, batch: int, gen) -> float:
    """MSE regression of student(x) onto y; returns R^2 on a held-out tenth."""
    order = torch.randperm(len(x), generator=gen).to(x.device)
    held = max(1, len(x) // 10)
    val, fit_idx = order[:held], order[held:]
    opt = torch.optim.Adam(student.parameters(), lr=lr)
    for _ in range(epochs):
        shuffled = fit_idx[torch.randperm(len(fit_idx), generator=gen).to(x.device)]
        for i in range(0, len(shuffled), batch):
            b = shuffled[i:i + batch]
            loss = ((student(x[b]) - y[b]) ** 2).mean()
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
    with torch.no_grad():
        residual = ((student(x[val]) - y[val]) ** 2).sum(1).mean()
        total = ((y[val] - y[val].mean(0)) ** 2).sum(1).mean()
    return float(1.0 - residual / total.clamp(min=1e-12))


def main(argv: list[str]) -> int:
    opts, overrides = parse_options(argv, OPTIONS)
    if overrides:
        raise SystemExit(f"distill: unknown options {sorted(overrides)}")
    if not opts["checkpoint"]:
        raise SystemExit("distill: checkpoint=<teacher run dir or model_N.pt> is required")
    from warp_snn import PopSAN  # noqa: PLC0415

    from .cli import resume_configs  # noqa: PLC0415
    from .env import LocomotionEnv  # noqa: PLC0415
    from .play import build_actor  # noqa: PLC0415

    device = str(opts["device"])
    path, payload = checkpoint.load_resume(str(opts["checkpoint"]), map_location=device)
    train, task = resume_configs(payload["config"], [f"device={device}"])
    task.env.num_envs = int(opts["num_envs"])
    task.domain_rand.push_robots = False
    env = LocomotionEnv(task, device=device)
    teacher = build_actor(train, env, payload["actor_state_dict"])
    torch.manual_seed(int(opts["seed"]))
    gen = torch.Generator().manual_seed(int(opts["seed"]))

    t0 = time.perf_counter()
    track, resets, (x, y) = rollout(env, teacher, int(opts["steps"]), collect=True)
    print(f"# teacher {path} ({train.actor}) on {train.task}, {env.num_envs} envs on {device}")
    print(f"teacher               tracking_lin_vel per step {track:.3f}, resets {resets}")
    noise = float(opts["noise"])
    if int(opts["noisy_steps"]) > 0:
        track, resets, (x2, y2) = rollout(env, teacher, int(opts["noisy_steps"]), collect=True, noise=noise)
        print(f"teacher + noise {noise:<5g} tracking_lin_vel per step {track:.3f}, resets {resets}")
        x, y = torch.cat([x, x2]), torch.cat([y, y2])
    p = train.policy
    backend = ("warp" if device.startswith("cuda") else "torch") if opts["backend"] == "auto" else opts["backend"]
    popsan = PopSAN(env.num_obs, env.num_actions, hidden_dims=tuple(p.actor_hidden_dims), pop_dim=p.pop_dim,
                    timesteps=int(opts["timesteps"]), mean_range=tuple(p.mean_range), std_init=p.encoder_std,
                    encoding=p.encoding, decoder_tanh=p.decoder_tanh, backend=backend, device=device)
    norm = str(opts["obs_normalization"]).lower() in ("1", "true", "yes")
    student = Student(popsan, x.mean(0) if norm else None, x.std(0).clamp(min=1e-3) if norm else None).to(device)
    x, y = x.clone(), y.clone()  # out of inference mode: autograd needs ordinary tensors
    r2 = fit(student, x, y, int(opts["epochs"]), float(opts["lr"]), int(opts["batch"]), gen)
    print(f"# {len(x)} samples collected and {opts['epochs']} epochs fitted in {time.perf_counter() - t0:.0f} s; "
          f"PopSAN {tuple(p.actor_hidden_dims)}, T={opts['timesteps']}, mean_range {tuple(p.mean_range)}, "
          f"{'standardised' if norm else 'task-scaled'} observations, backend {backend}")
    student.eval()
    track, resets, _ = rollout(env, student, int(opts["steps"]))
    print(f"PopSAN student        tracking_lin_vel per step {track:.3f}, resets {resets}, held-out R^2 {r2:.3f}")
    return 0
