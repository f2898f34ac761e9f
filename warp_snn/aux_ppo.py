"""PPO with the paper's auxiliary optimisation: L_all = sum_i lambda_i L_i (eq. 3), sum_i lambda_i = 1.

L_i is the clipped PPO surrogate of head i's Gaussian N(mu_i(s), sigma) on the same minibatch,
with the shared action std sigma and the importance ratio taken against the behaviour policy
that collected the data (the final head, whose log-probs the storage holds):

    r_i = exp(log N(a; mu_i, sigma) - log pi_old(a | s)),
    L_i = mean(max(-A r_i, -A clip(r_i, 1 - eps, 1 + eps))).

The value loss, the entropy bonus (of the acting, final head), the adaptive learning rate (KL of
the final head), gradient clipping, RND and symmetry are rsl-rl's PPO unchanged (`warp_snn.ppo_loop`:
its loop, with the policy loss replaced here). With aux_weights = (0, ..., 0, 1) it is plain PPO.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch

from .ppo_loop import SurrogatePPO, clipped_surrogate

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


class AuxiliaryPPO(SurrogatePPO):
    """PPO whose actor has several heads (`MultiStagePopSANActorModel`), trained by L_all.

    `aux_weights` (lambda_1..lambda_n, the last one for the final head) must be >= 0 and sum to 1;
    by default (0.3, 0.7) for 2 heads and (0.2, 0.3, 0.5) for 3. `update()` also reports
    `surrogate_head{i}` for every head; `surrogate` is the weighted sum (plus `kl_coef` x KL, when set).
    """

    def __init__(self, actor, critic, storage, aux_weights: Sequence[float] | None = None, **kwargs) -> None:
        super().__init__(actor, critic, storage, **kwargs)
        if not hasattr(self._raw_actor, "aux_log_probs"):
            raise TypeError("AuxiliaryPPO needs an actor with auxiliary heads (MultiStagePopSANActorModel), "
                            f"got {type(self._raw_actor).__name__}")
        num_heads = self._raw_actor.num_heads
        self.aux_weights = validate_aux_weights(
            default_aux_weights(num_heads) if aux_weights is None else aux_weights, num_heads)

    def policy_loss(self, batch, actions_log_prob: torch.Tensor) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """The lambda-weighted sum of every head's clipped surrogate (heads of weight 0 stay out of the
        graph: no backward through them, plain PPO exactly), and each head's loss to report."""
        head_log_probs = [*self._raw_actor.aux_log_probs(batch.actions), actions_log_prob]
        head_losses = [clipped_surrogate(lp, batch.old_actions_log_prob, batch.advantages, self.clip_param)
                       for lp in head_log_probs]
        loss = sum(w * l for w, l in zip(self.aux_weights, head_losses) if w != 0.0)
        return loss, {f"surrogate_head{i}": l.detach() for i, l in enumerate(head_losses)}
