"""How smoothly does an actor's action mean follow its weights? `python tools/profile.py sensitivity
checkpoint=<run or file> | <training arguments: task=a1_flat actor=mlp ...> [num_envs=64 settle=100
sigmas=1e-5,1e-4,1e-3 steps=1e-3,1e-2,1e-1 device=cpu seed=0]`.

Why: PPO assumes that a small step of the weights along the gradient of its surrogate objective changes the
policy a little and in the predicted direction. A spiking actor's mean moves in jumps (a neuron crossing its
threshold changes a rate by 1/T), so both can fail. From one rollout of the actor (a checkpoint's, or a fresh
one from training arguments) this prints:
- per parameter group, the rms and largest change of the action mean under Gaussian weight noise of each
  absolute size `sigma` (an Adam step moves every weight by about its learning rate);
- for steps of norm `eps` along the normalised gradient of PPO's unclipped surrogate -mean(A ratio) on one half
  of the rollout: the realised change of that loss on the half (`ratio` = realised / first-order prediction,
  1 for a smooth actor), on the held-out half, and for a random direction of the same norm.
"""

from __future__ import annotations

import torch

from .benchmark import float_list, parse_options

OPTIONS = {"checkpoint": None, "num_envs": 64, "settle": 100, "sigmas": "1e-5,1e-4,1e-3",
           "steps": "1e-3,1e-2,1e-1", "device": "cpu", "seed": 0}


def parameter_groups(actor) -> dict[str, list[torch.nn.Parameter]]:
    """The actor's mean-producing parameters by layer (weight and bias together); the action std is left out."""
    groups: dict[str, list] = {}
    for name, p in actor.named_parameters():
        if "std_param" in name or "log_std" in name:
            continue
        layer = name.rsplit(".", 1)[0] if name.endswith((".weight", ".bias")) else name
        groups.setdefault(layer, []).append(p)
    return groups


class Batch:
    """One rollout flattened: observations, actions, rollout log-probabilities and normalised advantages."""

    def __init__(self, storage):
        self.obs = storage.observations.flatten(0, 1)
        self.actions = storage.actions.flatten(0, 1)
        self.old_log_prob = storage.actions_log_prob.flatten(0, 1).reshape(-1)
        adv = storage.advantages.flatten(0, 1).reshape(-1)
        self.advantages = (adv - adv.mean()) / (adv.std() + 1e-8)

    def __len__(self) -> int:
        return self.advantages.shape[0]


def mean_and_loss(actor, batch: Batch, idx: torch.Tensor, grad: bool = False):
    """(action mean, -mean(A ratio)) of the samples `idx` under the actor's current weights."""
    with torch.set_grad_enabled(grad):
        actor(batch.obs[idx], stochastic_output=True)
        log_prob = actor.get_output_log_prob(batch.actions[idx])
        ratio = torch.exp(log_prob - batch.old_log_prob[idx])
        return actor.output_distribution_params[0].detach(), -(batch.advantages[idx] * ratio).mean()


def set_params(params, base, direction, scale: float) -> None:
    with torch.no_grad():
        for p, b, d in zip(params, base, direction, strict=True):
            p.copy_(b + scale * d)


def noise_table(actor, batch: Batch, sigmas: list[float], gen: torch.Generator) -> list[tuple]:
    """(group, sigma, rms and max change of the mean) for Gaussian weight noise, one group at a time."""
    every = torch.arange(len(batch), device=batch.advantages.device)
    mean0, _ = mean_and_loss(actor, batch, every)
    groups = parameter_groups(actor)
    groups["all"] = [p for ps in list(groups.values()) for p in ps]
    rows = []
    for name, params in groups.items():
        base = [p.detach().clone() for p in params]
        for sigma in sigmas:
            noise = [torch.randn(p.shape, generator=gen).to(p.device) for p in params]
            set_params(params, base, noise, sigma)
            delta = mean_and_loss(actor, batch, every)[0] - mean0
            rows.append((name, sigma, float(delta.pow(2).mean().sqrt()), float(delta.abs().max())))
        set_params(params, base, base, 0.0)  # back to the start
    return rows


def gradient_steps(actor, batch: Batch, steps: list[float], gen: torch.Generator) -> tuple[float, list[tuple]]:
    """(|gradient|, rows of (eps, realised, predicted, held-out realised, held-out predicted, random realised))."""
    params = parameter_groups(actor)
    params = [p for ps in params.values() for p in ps]
    perm = torch.randperm(len(batch), generator=gen).to(batch.advantages.device)
    half_a, half_b = perm[: len(batch) // 2], perm[len(batch) // 2:]
    _, loss_a = mean_and_loss(actor, batch, half_a, grad=True)
    grad_a = torch.autograd.grad(loss_a, params)
    _, loss_b = mean_and_loss(actor, batch, half_b, grad=True)
    grad_b = torch.autograd.grad(loss_b, params)
    norm = torch.sqrt(sum(g.pow(2).sum() for g in grad_a))
    unit = [g / norm for g in grad_a]
    along_b = float(sum((gb * u).sum() for gb, u in zip(grad_b, unit)))
    rand = [torch.randn(p.shape, generator=gen).to(p.device) for p in params]
    rand_norm = torch.sqrt(sum(r.pow(2).sum() for r in rand))
    rand = [r / rand_norm for r in rand]
    base = [p.detach().clone() for p in params]
    la, lb = float(loss_a.detach()), float(loss_b.detach())
    rows = []
    for eps in steps:
        set_params(params, base, unit, -eps)
        da = float(mean_and_loss(actor, batch, half_a)[1]) - la
        db = float(mean_and_loss(actor, batch, half_b)[1]) - lb
        set_params(params, base, rand, eps)
        dr = float(mean_and_loss(actor, batch, half_a)[1]) - la
        rows.append((eps, da, -eps * float(norm), db, -eps * along_b, dr))
    set_params(params, base, base, 0.0)  # back to the start
    return float(norm), rows


def main(argv: list[str]) -> int:
    opts, overrides = parse_options(argv, OPTIONS)
    from .probe_rollout import build_trainer, collect_rollout  # noqa: PLC0415

    source = str(opts["checkpoint"]) if opts["checkpoint"] else None
    if source is not None and overrides:
        raise SystemExit(f"sensitivity: with checkpoint= the run's own config is used; unknown options "
                         f"{sorted(overrides)}")
    train_args = [f"{k}={v}" for k, v in overrides.items()]
    trainer, env, what = build_trainer(source, train_args, opts["device"], opts["num_envs"])
    actor = trainer.alg.actor
    batch = Batch(collect_rollout(trainer, env, opts["settle"]))
    gen = torch.Generator().manual_seed(int(opts["seed"]))
    print(f"# action-mean sensitivity: {what}, actor {trainer.train.actor}, {len(batch)} samples "
          f"({env.num_envs} envs x {trainer.train.ppo.num_steps_per_env} steps) on {trainer.train.device}")
    print("# Gaussian weight noise of absolute size sigma, one parameter group at a time:")
    print(f"{'group':32s} {'sigma':>8s} {'rms dmean':>10s} {'max dmean':>10s}")
    for name, sigma, rms, largest in noise_table(actor, batch, float_list(opts["sigmas"]), gen):
        print(f"{name:32s} {sigma:8.0e} {rms:10.3g} {largest:10.3g}")
    norm, rows = gradient_steps(actor, batch, float_list(opts["steps"]), gen)
    print(f"# steps of norm eps along the surrogate gradient of half the rollout (|gradient| {norm:.3g}); "
          f"change of -mean(A ratio):")
    print(f"{'eps':>8s} {'realised':>10s} {'predicted':>10s} {'ratio':>7s} {'held-out':>10s} {'predicted':>10s} "
          f"{'random dir':>10s}")
    for eps, da, pa, db, pb, dr in rows:
        print(f"{eps:8.0e} {da:+10.2e} {pa:+10.2e} {da / pa if pa else float('nan'):+7.2f} {db:+10.2e} "
              f"{pb:+10.2e} {dr:+10.2e}")
    return 0
