"""Named parameter groups of the actors, for `policy.frozen=[...]`: which of them PPO (or distillation) leaves
as they are.

Why: a trained PopSAN's mean is a discontinuous function of its spiking synapses' and encoder's weights (a
spike flips for a step of 1e-6), so every PPO step on them moves the policy by far more than the surrogate
gradient says and the move does not generalise, while its decoder (a linear readout of the output
populations' firing rates) and its action std move it smoothly (`profile.py kl`, docs/benchmarks.md,
2026-12-21 night). Freezing the spiking part fine-tunes a distilled student through the readout alone.
"""

from __future__ import annotations

POPSAN_GROUPS = ("encoder", "synapses", "decoder", "std")
MULTISTAGE_GROUPS = ("shrink", "aux")  # with stages > 1: the shrinking weights and the auxiliary heads
MLP_GROUPS = ("std",)
# the override that trains a PopSAN's readout alone (decoder and std), the fine-tune that keeps a distilled walk
READOUT_ONLY = "policy.frozen=[encoder,synapses]"


def actor_groups(actor: str, stages: int) -> tuple[str, ...]:
    """The groups `policy.frozen` may name for this actor."""
    if actor != "popsan":
        return MLP_GROUPS
    return POPSAN_GROUPS + (MULTISTAGE_GROUPS if stages > 1 else ())


def unknown_group(groups, actor: str, stages: int) -> tuple[str, str] | None:
    """(the first of `groups` this actor lacks, why) for the callers' error messages; None when all exist."""
    valid = actor_groups(actor, stages)
    for group in groups:
        if group not in valid:
            return group, f"is not a parameter group of the {actor} actor (one of {', '.join(valid)})"
    return None


def parameter_group(name: str) -> str | None:
    """The group of an rsl-rl actor's parameter (`distribution.std_param`, `mlp.synapses.0.weight`, ...);
    None for the MLP's layers."""
    if name.startswith("distribution."):
        return "std"
    name = name.removeprefix("mlp.")
    for prefix, group in (("aux_", "aux"), ("shrink_", "shrink"), ("encoder_", "encoder"),
                          ("synapses.", "synapses"), ("decoder_", "decoder")):
        if name.startswith(prefix):
            return group
    return None


def freeze(actor, groups) -> tuple[int, int]:
    """Turns off the gradients of the actor's parameters in `groups` (the optimizer then skips them: their
    gradients stay None); returns (frozen, all) parameter counts."""
    frozen = total = 0
    for name, param in actor.named_parameters():
        total += param.numel()
        if parameter_group(name) in groups:
            param.requires_grad_(False)
            frozen += param.numel()
    return frozen, total


def readout_cache_applies(train) -> bool:
    """Whether a run's PPO update can decode the output rates its rollout recorded (`policy.readout_cache`):
    a single-stage PopSAN trained by PPO (not distilled, no RMA) with its spiking part frozen, a deterministic
    encoder and no observation normaliser (warp_snn.rsl_rl_actor.PopSANActorModel.enable_readout_cache)."""
    p = train.policy
    return (p.readout_cache and train.actor == "popsan" and train.stages == 1 and train.teacher is None
            and train.rma.phase == "off" and {"encoder", "synapses"} <= set(p.frozen)
            and p.encoding == "deterministic" and not p.obs_normalization)
