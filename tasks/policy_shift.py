"""How far a PPO update moved the policy its rollout was sampled from.

Per rollout sample: KL(old || new) of the action distributions and the probability ratio of the action taken.
The trainer logs their mean and the fraction of samples whose ratio left PPO's clip range after the whole
update (SB3's approx_kl and clip_fraction, there per minibatch); the kl probe scores held-out samples with
them. A spiking actor whose mean moves in jumps under small weight steps shows it here as a large clip
fraction at a small KL budget.
"""

from __future__ import annotations

import contextlib

import torch


def policy_shift(actor, observations, actions, old_log_prob, old_params) -> tuple[torch.Tensor, torch.Tensor]:
    """(KL (B,), ratio (B,)) of the actor's current weights against the rollout's distribution parameters
    `old_params` and log-probabilities `old_log_prob` of `actions`; device tensors, no host sync. Runs in
    inference mode, as the rollout does (the same path: the PopSAN's inference CUDA graph on the GPU)."""
    with torch.inference_mode():
        actor(observations, stochastic_output=True)
        log_prob = actor.get_output_log_prob(actions)
        kl = actor.get_kl_divergence(old_params, actor.output_distribution_params)
        return kl, torch.exp(log_prob - old_log_prob.reshape(-1))


def rollout_shift(actor, storage, clip: float, max_envs: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(mean KL, clip fraction) on the rollout steps of the first `max_envs` envs of rsl-rl's storage (its data
    stays in place after the update), as 0-dim device tensors."""
    m = min(int(max_envs), storage.num_envs)
    stored = actor.decoding_stored_rates() if getattr(actor, "readout_cache", False) else contextlib.nullcontext()
    with stored:  # a readout-caching PopSAN decodes the rates its rollout recorded (warp_snn.rsl_rl_actor)
        kl, ratio = policy_shift(actor, storage.observations[:, :m].flatten(0, 1),
                                 storage.actions[:, :m].flatten(0, 1), storage.actions_log_prob[:, :m].flatten(0, 1),
                                 tuple(p[:, :m].flatten(0, 1) for p in storage.distribution_params))
    return kl.mean(), ((ratio - 1.0).abs() > clip).to(torch.float32).mean()
