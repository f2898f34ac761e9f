"""Shared helpers of the PPO tests: a rollout through rsl-rl's real act / process_env_step path."""

from __future__ import annotations

import torch


def fill_rollout(alg, make_obs, num_envs: int, steps: int, seed: int = 1, reward_scale: float = 1.0,
                 device: str = "cpu") -> None:
    """Fill `alg`'s storage through act / process_env_step / compute_returns with observations from
    `make_obs(generator)` and Gaussian rewards (times `reward_scale`), seeded, drawn on the CPU and handed to
    `alg` on `device`."""
    generator = torch.Generator().manual_seed(seed)
    torch.manual_seed(seed)
    alg.train_mode()
    with torch.inference_mode():
        obs = make_obs(generator).to(device)
        for _ in range(steps):
            alg.act(obs)
            obs = make_obs(generator).to(device)
            rewards = (torch.randn(num_envs, generator=generator) * reward_scale).to(device)
            alg.process_env_step(obs, rewards, torch.zeros(num_envs, dtype=torch.long, device=device), {})
        alg.compute_returns(obs)


def paired_updates(reference, other, rollout, seed: int = 5) -> tuple[dict, dict]:
    """`other` takes `reference`'s weights, both collect the same rollout and update under the same seed;
    their loss dicts."""
    other.actor.load_state_dict(reference.actor.state_dict())
    other.critic.load_state_dict(reference.critic.state_dict())
    losses = []
    for alg in (reference, other):
        rollout(alg)
    for alg in (reference, other):
        torch.manual_seed(seed)
        losses.append(alg.update())
    return losses[0], losses[1]
