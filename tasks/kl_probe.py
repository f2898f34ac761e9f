"""PPO's per-minibatch KL against learning rates: `python tools/profile.py kl checkpoint=<run or file> [lrs=0,1e-5,1e-4,1e-3 num_envs=64 device=cpu]`.

Why: rsl-rl's adaptive schedule divides the learning rate whenever a minibatch's KL to the rollout policy
exceeds 2 x desired_kl. This probe loads a training checkpoint, collects one rollout with its policy (after
`settle` steps that spread the episodes), then runs one full PPO update per learning rate, each from the same
weights, optimizer state and rollout, with that rate held fixed, and prints the KL of every minibatch. A
spiking actor's KL at tiny rates shows whether the adaptive rule can work for it (docs/benchmarks.md).
"""

from __future__ import annotations

import copy

import torch

from .benchmark import float_list, parse_options


def update_kls(alg, rollout, lr: float) -> list[float]:
    """One PPO update of `alg` on a copy of `rollout` at the fixed rate `lr`: the KL of each minibatch."""
    kls: list[float] = []
    actor = alg.actor
    kl_divergence = actor.get_kl_divergence

    def recorded(old, new):
        kl = kl_divergence(old, new)
        kls.append(float(kl.mean()))
        return kl

    alg.storage = copy.deepcopy(rollout)
    alg.schedule, alg.learning_rate = "adaptive", lr  # adaptive only so that PPO computes the KL ...
    step = alg.optimizer.step

    def fixed_rate_step(*args, **kwargs):  # ... while the rate it would adapt is put back before each step
        for group in alg.optimizer.param_groups:
            group["lr"] = lr
        return step(*args, **kwargs)

    actor.get_kl_divergence, alg.optimizer.step = recorded, fixed_rate_step
    try:
        alg.update()
    finally:
        actor.get_kl_divergence, alg.optimizer.step = kl_divergence, step
    return kls


def main(argv: list[str]) -> int:
    opts, overrides = parse_options(argv, {"checkpoint": None, "lrs": "0,1e-5,1e-4,1e-3", "num_envs": 64,
                                           "device": "cpu", "settle": 150})
    if overrides:
        raise SystemExit(f"kl: unknown options {sorted(overrides)}")
    if not opts["checkpoint"]:
        raise SystemExit("kl: checkpoint=<run dir or model_N.pt> is required")
    from .probe_rollout import build_trainer, collect_rollout  # noqa: PLC0415

    lrs = float_list(opts["lrs"])
    trainer, env, path = build_trainer(str(opts["checkpoint"]), [], opts["device"], opts["num_envs"])
    train, alg = trainer.train, trainer.alg
    collect_rollout(trainer, env, opts["settle"])
    rollout = copy.deepcopy(alg.storage)
    start = {"actor": copy.deepcopy(alg.actor.state_dict()), "critic": copy.deepcopy(alg.critic.state_dict()),
             "optimizer": copy.deepcopy(alg.optimizer.state_dict())}
    print(f"# KL per minibatch against the rollout policy: {path}, actor {train.actor}, {env.num_envs} envs on "
          f"{train.device}, {train.ppo.num_learning_epochs} epochs x {train.ppo.num_mini_batches} minibatches")
    for lr in lrs:
        alg.actor.load_state_dict(start["actor"])
        alg.critic.load_state_dict(start["critic"])
        alg.optimizer.load_state_dict(start["optimizer"])
        kls = update_kls(alg, rollout, lr)
        above = sum(k > 2 * train.ppo.desired_kl for k in kls)
        print(f"lr {lr:<8g} KL " + " ".join(f"{k:.2g}" for k in kls) +
              f"   ({above}/{len(kls)} above 2 x desired_kl = {2 * train.ppo.desired_kl:g})")
    return 0
