"""PPO with the paper's auxiliary optimisation: L_all = sum_i lambda_i L_i (eq. 3), sum_i lambda_i = 1.

L_i is the clipped PPO surrogate of head i's Gaussian N(mu_i(s), sigma) on the same minibatch,
with the shared action std sigma and the importance ratio taken against the behaviour policy
that collected the data (the final head, whose log-probs the storage holds):

    r_i = exp(log N(a; mu_i, sigma) - log pi_old(a | s)),
    L_i = mean(max(-A r_i, -A clip(r_i, 1 - eps, 1 + eps))).

The value loss, the entropy bonus (of the acting, final head), the adaptive learning rate (KL of
the final head), gradient clipping, RND and symmetry are rsl-rl's PPO unchanged; `update()` is its
loop with the one surrogate line replaced. With aux_weights = (0, ..., 0, 1) it is plain PPO.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from rsl_rl.algorithms import PPO
from torch import nn

DEFAULT_AUX_WEIGHTS = {1: (1.0,), 2: (0.3, 0.7), 3: (0.2, 0.3, 0.5)}


def default_aux_weights(num_heads: int) -> tuple[float, ...]:
    """lambda for n heads: the table above, else a linear ramp i / sum(i) favouring the final head."""
    if num_heads in DEFAULT_AUX_WEIGHTS:
        return DEFAULT_AUX_WEIGHTS[num_heads]
    total = num_heads * (num_heads + 1) / 2
    return tuple((i + 1) / total for i in range(num_heads))


def validate_aux_weights(weights: Sequence[float], num_heads: int) -> tuple[float, ...]:
    weights = tuple(float(w) for w in weights)
    if len(weights) != num_heads:
        raise ValueError(f"AuxiliaryPPO: aux_weights needs one weight per head ({num_heads}), got {weights}")
    if any(not math.isfinite(w) or w < 0.0 for w in weights):
        raise ValueError(f"AuxiliaryPPO: aux_weights must be finite and >= 0, got {weights}")
    if abs(sum(weights) - 1.0) > 1e-6:
        raise ValueError(f"AuxiliaryPPO: aux_weights must sum to 1, got {weights} (sum {sum(weights)})")
    return weights


def clipped_surrogate(log_prob: torch.Tensor, old_log_prob: torch.Tensor, advantages: torch.Tensor,
                      clip_param: float) -> torch.Tensor:
    """rsl-rl's PPO surrogate loss, term for term."""
    ratio = torch.exp(log_prob - torch.squeeze(old_log_prob))
    surrogate = -torch.squeeze(advantages) * ratio
    surrogate_clipped = -torch.squeeze(advantages) * torch.clamp(ratio, 1.0 - clip_param, 1.0 + clip_param)
    return torch.max(surrogate, surrogate_clipped).mean()


class AuxiliaryPPO(PPO):
    """PPO whose actor has several heads (`MultiStagePopSANActorModel`), trained by L_all.

    `aux_weights` (lambda_1..lambda_n, the last one for the final head) must be >= 0 and sum to 1;
    by default (0.3, 0.7) for 2 heads and (0.2, 0.3, 0.5) for 3. `update()` also reports
    `surrogate_head{i}` for every head; `surrogate` is the weighted sum.
    """

    def __init__(self, actor, critic, storage, aux_weights: Sequence[float] | None = None, **kwargs) -> None:
        super().__init__(actor, critic, storage, **kwargs)
        if not hasattr(self._raw_actor, "aux_log_probs"):
            raise TypeError("AuxiliaryPPO needs an actor with auxiliary heads (MultiStagePopSANActorModel), "
                            f"got {type(self._raw_actor).__name__}")
        num_heads = self._raw_actor.num_heads
        self.aux_weights = validate_aux_weights(
            default_aux_weights(num_heads) if aux_weights is None else aux_weights, num_heads)

    def update(self) -> dict[str, float]:  # noqa: C901 - mirrors PPO.update
        mean_value_loss = 0
        mean_surrogate_loss = 0
        mean_head_losses = [0.0] * len(self.aux_weights)
        mean_entropy = 0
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
                head_log_probs = [*self._raw_actor.aux_log_probs(batch.actions), actions_log_prob]
                values = self.critic(batch.observations, masks=batch.masks, hidden_state=batch.hidden_states[1])
                distribution_params = tuple(p[:original_batch_size] for p in self.actor.output_distribution_params)
                entropy = self.actor.output_entropy[:original_batch_size]

                if self.desired_kl is not None and self.schedule == "adaptive":
                    self._adapt_learning_rate(batch, distribution_params)

                # the one change to PPO: a lambda-weighted sum of every head's clipped surrogate
                head_losses = [clipped_surrogate(lp, batch.old_actions_log_prob, batch.advantages, self.clip_param)
                               for lp in head_log_probs]
                # (heads of weight 0 stay out of the graph: no backward through them, plain PPO exactly)
                surrogate_loss = sum(w * l for w, l in zip(self.aux_weights, head_losses) if w != 0.0)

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
            mean_head_losses = [m + l.item() for m, l in zip(mean_head_losses, head_losses)]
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
        loss_dict.update({f"surrogate_head{i}": m / num_updates for i, m in enumerate(mean_head_losses)})
        if self.rnd:
            loss_dict["rnd"] = mean_rnd_loss / num_updates
        if self.symmetry:
            loss_dict["symmetry"] = mean_symmetry_loss / num_updates
        self.storage.clear()
        return loss_dict

    def _adapt_learning_rate(self, batch, distribution_params) -> None:
        """rsl-rl's KL-adaptive learning rate, on the acting (final) head."""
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
