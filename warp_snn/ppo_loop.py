"""rsl-rl's PPO update loop with its policy loss open to change, and PPO with a KL penalty.

`SurrogatePPO.update()` is rsl-rl 5.5's `PPO.update()` term for term, except that the policy loss comes
from `policy_loss()` (by default rsl-rl's clipped surrogate) and that, with `kl_coef` > 0, the loss gains
kl_coef * mean KL(pi_old || pi_new) of the acting distribution on each minibatch (the penalty of Schulman
et al. 2017, section 4, here beside the clip).

Why the penalty: a spiking actor's mean moves in jumps under small weight steps (a neuron crossing its
threshold moves a rate by 1/T, and the flip propagates through the later layers and timesteps), so after a
few minibatch steps most samples' ratios are outside PPO's clip range (docs/benchmarks.md, 2026-12-14 night:
clip fraction 0.9-0.98 for a trained PopSAN, 0.65 for the MLP). The clipped surrogate has no gradient there,
so nothing pulls those samples' means back and the policy random-walks; the KL term's gradient does pull
them back toward the rollout's policy, while the surrogate's pushes along the advantage.
"""

from __future__ import annotations

import math

import torch
from rsl_rl.algorithms import PPO
from torch import nn


def clipped_surrogate(log_prob: torch.Tensor, old_log_prob: torch.Tensor, advantages: torch.Tensor,
                      clip_param: float) -> torch.Tensor:
    """rsl-rl's PPO surrogate loss, term for term."""
    ratio = torch.exp(log_prob - torch.squeeze(old_log_prob))
    surrogate = -torch.squeeze(advantages) * ratio
    surrogate_clipped = -torch.squeeze(advantages) * torch.clamp(ratio, 1.0 - clip_param, 1.0 + clip_param)
    return torch.max(surrogate, surrogate_clipped).mean()


def validate_kl_coef(kl_coef: float) -> float:
    kl_coef = float(kl_coef)
    if not math.isfinite(kl_coef) or kl_coef < 0.0:
        raise ValueError(f"PPO: kl_coef must be finite and >= 0, got {kl_coef}")
    return kl_coef


class SurrogatePPO(PPO):
    """rsl-rl's PPO whose policy loss subclasses replace (`policy_loss`), with an optional KL penalty.

    `kl_coef` = 0 is rsl-rl's PPO exactly (same losses, same steps). With `kl_coef` > 0, `update()` also
    reports `kl_penalty`: the mean KL(pi_old || pi_new) over the minibatches, before each step.
    """

    def __init__(self, actor, critic, storage, kl_coef: float = 0.0, **kwargs) -> None:
        super().__init__(actor, critic, storage, **kwargs)
        self.kl_coef = validate_kl_coef(kl_coef)

    def policy_loss(self, batch, actions_log_prob: torch.Tensor) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """(the policy's loss on `batch`, named parts of it to report); rsl-rl's clipped surrogate here."""
        return clipped_surrogate(actions_log_prob, batch.old_actions_log_prob, batch.advantages,
                                 self.clip_param), {}

    def update(self) -> dict[str, float]:  # noqa: C901 - mirrors PPO.update
        mean_value_loss = 0
        mean_surrogate_loss = 0
        mean_parts: dict[str, float] = {}
        mean_entropy = 0
        mean_kl = 0.0
        mean_rnd_loss = 0 if self.rnd else None
        mean_symmetry_loss = 0 if self.symmetry else None

        if self.actor.is_recurrent or self.critic.is_recurrent:
            generator = self.storage.recurrent_mini_batch_generator(self.num_mini_batches, self.num_learning_epochs)
        else:
            generator = self.storage.mini_batch_generator(self.num_mini_batches, self.num_learning_epochs)

        for batch in generator:
            original_batch_size = batch.observations.batch_size[0]
            if self.normalize_advantage_per_mini_batch:
                with torch.no_grad():
                    batch.advantages = (batch.advantages - batch.advantages.mean()) / (batch.advantages.std() + 1e-8)
            if self.symmetry:
                self.symmetry.augment_batch(batch, original_batch_size)

            with torch.amp.autocast(device_type=torch.device(self.device).type, enabled=self.use_mixed_precision,
                                    dtype=torch.bfloat16):
                self.actor(batch.observations, masks=batch.masks, hidden_state=batch.hidden_states[0],
                           stochastic_output=True)
                actions_log_prob = self.actor.get_output_log_prob(batch.actions)
                values = self.critic(batch.observations, masks=batch.masks, hidden_state=batch.hidden_states[1])
                distribution_params = tuple(p[:original_batch_size] for p in self.actor.output_distribution_params)
                entropy = self.actor.output_entropy[:original_batch_size]

                if self.desired_kl is not None and self.schedule == "adaptive":
                    self._adapt_learning_rate(batch, distribution_params)

                surrogate_loss, parts = self.policy_loss(batch, actions_log_prob)
                if self.kl_coef > 0.0:
                    kl = self.actor.get_kl_divergence(batch.old_distribution_params, distribution_params).mean()
                    surrogate_loss = surrogate_loss + self.kl_coef * kl

                if self.use_clipped_value_loss:
                    value_clipped = batch.values + (values - batch.values).clamp(-self.clip_param, self.clip_param)
                    value_losses = (values - batch.returns).pow(2)
                    value_losses_clipped = (value_clipped - batch.returns).pow(2)
                    value_loss = torch.max(value_losses, value_losses_clipped).mean()
                else:
                    value_loss = (batch.returns - values).pow(2).mean()

                loss = surrogate_loss + self.value_loss_coef * value_loss - self.entropy_coef * entropy.mean()

                rnd_loss = self.rnd.compute_loss(batch.observations[:original_batch_size]) if self.rnd else None
                if self.symmetry:
                    symmetry_loss = self.symmetry.compute_loss(self.actor, batch, original_batch_size)
                    if self.symmetry.use_mirror_loss:
                        loss = loss + self.symmetry.mirror_loss_coeff * symmetry_loss

            self.optimizer.zero_grad()
            loss.backward()
            if self.rnd:
                self.rnd.optimizer.zero_grad()
                rnd_loss.backward()
            if self.is_multi_gpu:
                self.reduce_parameters()
            nn.utils.clip_grad_norm_(self.actor.parameters(), self.max_grad_norm)
            nn.utils.clip_grad_norm_(self.critic.parameters(), self.max_grad_norm)
            self.optimizer.step()
            if self.rnd:
                self.rnd.optimizer.step()

            mean_value_loss += value_loss.item()
            mean_surrogate_loss += surrogate_loss.item()
            for name, part in parts.items():
                mean_parts[name] = mean_parts.get(name, 0.0) + part.item()
            if self.kl_coef > 0.0:
                mean_kl += kl.item()
            mean_entropy += entropy.mean().item()
            if mean_rnd_loss is not None:
                mean_rnd_loss += rnd_loss.item()
            if mean_symmetry_loss is not None:
                mean_symmetry_loss += symmetry_loss.item()

        obs = self.storage.observations.flatten(0, 1)
        self.actor.update_normalization(obs)
        self.critic.update_normalization(obs)
        if self.rnd:
            self.rnd.update_normalization(obs)

        num_updates = self.num_learning_epochs * self.num_mini_batches
        loss_dict = {
            "value": mean_value_loss / num_updates,
            "surrogate": mean_surrogate_loss / num_updates,
            "entropy": mean_entropy / num_updates,
        }
        loss_dict.update({name: total / num_updates for name, total in mean_parts.items()})
        if self.kl_coef > 0.0:
            loss_dict["kl_penalty"] = mean_kl / num_updates
        if self.rnd:
            loss_dict["rnd"] = mean_rnd_loss / num_updates
        if self.symmetry:
            loss_dict["symmetry"] = mean_symmetry_loss / num_updates
        self.storage.clear()
        return loss_dict

    def _adapt_learning_rate(self, batch, distribution_params) -> None:
        """rsl-rl's KL-adaptive learning rate, on the acting head."""
        with torch.inference_mode():
            kl = self.actor.get_kl_divergence(batch.old_distribution_params, distribution_params)
            kl_mean = torch.mean(kl)
            if self.is_multi_gpu:
                torch.distributed.all_reduce(kl_mean, op=torch.distributed.ReduceOp.SUM)
                kl_mean /= self.gpu_world_size
            if self.gpu_global_rank == 0:
                if kl_mean > self.desired_kl * 2.0:
                    self.learning_rate = max(1e-5, self.learning_rate / 1.5)
                elif kl_mean < self.desired_kl / 2.0 and kl_mean > 0.0:
                    self.learning_rate = min(1e-2, self.learning_rate * 1.5)
            if self.is_multi_gpu:
                lr_tensor = torch.tensor(self.learning_rate, device=self.device)
                torch.distributed.broadcast(lr_tensor, src=0)
                self.learning_rate = lr_tensor.item()
            for param_group in self.optimizer.param_groups:
                param_group["lr"] = self.learning_rate
