"""rsl-rl's PPO update loop with its policy loss open to change, and PPO with a KL penalty.

`SurrogatePPO.update()` is rsl-rl 5.5's `PPO.update()` term for term, except that the policy loss comes
from `policy_loss()` (by default rsl-rl's clipped surrogate) and that, with `kl_coef` > 0, the loss gains
kl_coef * mean KL(pi_old || pi_new) of the acting distribution on each minibatch (the penalty of Schulman
et al. 2017, section 4, here beside the clip). Its loss means are summed on the device (in float64: the same
numbers as rsl-rl's sum of `.item()`s) and read once per update, not once per minibatch.

With `sync_free_update=True` the KL-adaptive learning rate lives on the device as well (`DeviceRate`), so a
minibatch step never waits for the GPU: rsl-rl decides each step's rate on the host from that minibatch's KL,
which stalls the CPU until the GPU has caught up, twenty times per update, and leaves the GPU idle while the
next step's kernels are queued (the MLP's update: 55 ms of CUDA time in 182 ms, H200, docs/benchmarks.md).

Why the penalty: a spiking actor's mean moves in jumps under small weight steps (a neuron crossing its
threshold moves a rate by 1/T, and the flip propagates through the later layers and timesteps), so after a
few minibatch steps most samples' ratios are outside PPO's clip range (docs/benchmarks.md, 2026-12-14 night:
clip fraction 0.9-0.98 for a trained PopSAN, 0.65 for the MLP). The clipped surrogate has no gradient there,
so nothing pulls those samples' means back and the policy random-walks; the KL term's gradient does pull
them back toward the rollout's policy, while the surrogate's pushes along the advantage.
"""

from __future__ import annotations

import contextlib
import functools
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


class DeviceRate:
    """rsl-rl's KL-adaptive learning rate kept on the device: the same rule, in float64 as rsl-rl's Python
    floats (so the same rates), decided without a host sync.

    `begin()` puts the rate the update starts from into every parameter group as a tensor (the float64 one on
    the CPU, whose Adam reads a tensor rate as its exact value; a float32 copy on CUDA, for fused Adam, which
    reads it on the device); `adapt(kl_mean)` moves it as rsl-rl does (/1.5 above twice the desired KL, x1.5
    below half of it, within [1e-5, 1e-2]); `end()` hands the final rate back as a float and restores float
    rates in the groups (checkpoints and loggers read floats).
    """

    LOW, HIGH, FACTOR = 1e-5, 1e-2, 1.5  # rsl-rl 5.5's bounds and factor

    def __init__(self, optimizer: torch.optim.Optimizer, device, float32_groups: bool | None = None) -> None:
        self.optimizer = optimizer
        self.device = torch.device(device)
        self.rate = torch.zeros((), dtype=torch.float64, device=self.device)
        if float32_groups is None:
            float32_groups = self.device.type != "cpu"
        self.group_rate = torch.zeros((), device=self.device) if float32_groups else self.rate

    def begin(self, learning_rate: float) -> None:
        self.rate.fill_(float(learning_rate))
        if self.group_rate is not self.rate:
            self.group_rate.copy_(self.rate)
        for group in self.optimizer.param_groups:
            group["lr"] = self.group_rate

    def adapt(self, kl_mean: torch.Tensor, desired_kl: float, src_rank: int | None = None) -> None:
        lr = self.rate
        up = kl_mean > desired_kl * 2.0
        down = (kl_mean < desired_kl / 2.0) & (kl_mean > 0.0)
        new = torch.where(up, (lr / self.FACTOR).clamp(min=self.LOW),
                          torch.where(down, (lr * self.FACTOR).clamp(max=self.HIGH), lr))
        if src_rank is not None:  # every rank computed the same from the all-reduced KL; rank 0's rules
            torch.distributed.broadcast(new, src=src_rank)
        lr.copy_(new)
        if self.group_rate is not lr:
            self.group_rate.copy_(lr)

    def end(self) -> float:
        rate = float(self.rate)  # the update's one host sync for its rate
        for group in self.optimizer.param_groups:
            group["lr"] = rate
        return rate


def fused_adam_twin(optimizer: torch.optim.Optimizer, capturable: bool = False) -> torch.optim.Optimizer:
    """The same Adam (or AdamW) over the same parameters with `fused=True`: one kernel per step, and a rate
    it can read from a CUDA tensor (the foreach Adam refuses a tensor rate). It stays fused when a
    checkpoint's optimizer state is loaded into it (a state dict carries its groups' `fused` and `foreach`
    flags, which would otherwise replace these; `_stay_fused`). `capturable` lets a CUDA graph capture its step.
    """
    if type(optimizer) not in (torch.optim.Adam, torch.optim.AdamW):
        raise ValueError(f"sync_free_update needs Adam or AdamW, got {type(optimizer).__name__}")
    if len(optimizer.param_groups) != 1 or optimizer.state:
        raise ValueError("sync_free_update: the optimizer must be fresh, with one parameter group")
    kwargs = {k: v for k, v in optimizer.defaults.items() if k not in ("foreach", "fused", "capturable")}
    twin = type(optimizer)(optimizer.param_groups[0]["params"], **kwargs, fused=True, capturable=capturable)
    twin.register_load_state_dict_post_hook(functools.partial(_stay_fused, capturable=capturable))
    return twin


def _stay_fused(optimizer: torch.optim.Optimizer, capturable: bool) -> None:
    """After `load_state_dict`: the groups fused again, each parameter's step count a float32 tensor on its
    device as fused Adam keeps it (an unfused Adam's state holds it on the host)."""
    for group in optimizer.param_groups:
        group.update(fused=True, foreach=False, capturable=capturable)
        for param in group["params"]:
            state = optimizer.state.get(param)
            if state and "step" in state:
                state["step"] = torch.as_tensor(state["step"], dtype=torch.float32).to(param.device)


@contextlib.contextmanager
def capturable_sampling(distribution):
    """Inside, `distribution.sample()` draws through the torch distribution's `rsample`: the same numbers from
    the same generator state, without `torch.normal(mean, std)`'s host-side check that every std is >= 0 (an
    `.item()`, which a CUDA graph capture refuses). rsl-rl's update forward samples an action it discards."""
    if distribution is None or not hasattr(distribution, "_distribution"):
        yield
        return
    distribution.sample = lambda: distribution._distribution.rsample().detach()
    try:
        yield
    finally:
        del distribution.sample


class LossTally:
    """Per-name float64 sums of the update's minibatch losses on the device, added in place (a captured step
    adds into the same tensors at every replay) and read with one host sync: rsl-rl's sums of `.item()`s,
    the same numbers (float32 values summed in float64 from zero, in the same order)."""

    def __init__(self, device) -> None:
        self.device = device
        self.sums: dict[str, torch.Tensor] = {}

    def add(self, name: str, value: torch.Tensor) -> None:
        if name not in self.sums:
            self.sums[name] = torch.zeros((), dtype=torch.float64, device=self.device)
        self.sums[name].add_(value.detach().to(torch.float64))

    def reset(self) -> None:
        for total in self.sums.values():
            total.zero_()

    def means(self, count: int) -> dict[str, float]:
        names = list(self.sums)
        totals = torch.stack([self.sums[n] for n in names]).tolist() if names else []
        return {name: total / count for name, total in zip(names, totals, strict=True)}


class SurrogatePPO(PPO):
    """rsl-rl's PPO whose policy loss subclasses replace (`policy_loss`), with an optional KL penalty.

    `kl_coef` = 0 is rsl-rl's PPO exactly (same losses, same steps). With `kl_coef` > 0, `update()` also
    reports `kl_penalty`: the mean KL(pi_old || pi_new) over the minibatches, before each step.
    `sync_free_update` keeps the adaptive rate on the device (`DeviceRate`; on CUDA with fused Adam): the
    same rates and, on the CPU, the same steps. `graph_update` also replays each minibatch step from a CUDA
    graph (warp_snn.ppo_graph; implies `sync_free_update`).
    """

    def __init__(self, actor, critic, storage, kl_coef: float = 0.0, sync_free_update: bool = False,
                 graph_update: bool = False, **kwargs) -> None:
        super().__init__(actor, critic, storage, **kwargs)
        self.kl_coef = validate_kl_coef(kl_coef)
        self.device_rate = None
        self.graph_step = None
        self._tally = LossTally(self.device)
        if graph_update:
            from .ppo_graph import GraphedMinibatchStep  # noqa: PLC0415 - the module builds on this one

            self.graph_step = GraphedMinibatchStep(self)  # checks what a captured step cannot hold
        if sync_free_update or graph_update:
            if torch.device(self.device).type == "cuda":
                self.optimizer = fused_adam_twin(self.optimizer, capturable=graph_update)
            self.device_rate = DeviceRate(self.optimizer, self.device)

    def policy_loss(self, batch, actions_log_prob: torch.Tensor) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """(the policy's loss on `batch`, named parts of it to report); rsl-rl's clipped surrogate here."""
        return clipped_surrogate(actions_log_prob, batch.old_actions_log_prob, batch.advantages,
                                 self.clip_param), {}

    def update(self) -> dict[str, float]:
        tally = self._tally
        tally.reset()
        adaptive = self.desired_kl is not None and self.schedule == "adaptive"
        if self.device_rate is not None:  # the rate as a device tensor for this update's steps
            self.device_rate.begin(self.learning_rate)

        if self.actor.is_recurrent or self.critic.is_recurrent:
            generator = self.storage.recurrent_mini_batch_generator(self.num_mini_batches, self.num_learning_epochs)
        else:
            generator = self.storage.mini_batch_generator(self.num_mini_batches, self.num_learning_epochs)
        for batch in generator:
            if self.graph_step is not None:
                self.graph_step.run(batch, tally, adaptive)
            else:
                self.optimizer.zero_grad()
                self.minibatch_step(batch, tally, adaptive)
        if self.graph_step is not None:
            self.graph_step.update_done()
        if self.device_rate is not None:
            self.learning_rate = self.device_rate.end()

        obs = self.storage.observations.flatten(0, 1)
        self.actor.update_normalization(obs)
        self.critic.update_normalization(obs)
        if self.rnd:
            self.rnd.update_normalization(obs)
        self.storage.clear()
        return tally.means(self.num_learning_epochs * self.num_mini_batches)

    def minibatch_step(self, batch, tally: LossTally, adaptive: bool) -> None:  # noqa: C901 - mirrors PPO.update
        """One step of rsl-rl's update loop on `batch` (gradients already zeroed): forward, losses (added to
        `tally`), backward, clipping, the optimizer's step. Nothing in it reads a value back to the host."""
        original_batch_size = batch.observations.batch_size[0]
        if self.normalize_advantage_per_mini_batch:
            with torch.no_grad():
                batch.advantages = (batch.advantages - batch.advantages.mean()) / (batch.advantages.std() + 1e-8)
        if self.symmetry:
            self.symmetry.augment_batch(batch, original_batch_size)

        with torch.amp.autocast(device_type=torch.device(self.device).type, enabled=self.use_mixed_precision,
                                dtype=torch.bfloat16):
            with capturable_sampling(self.actor.distribution):
                self.actor(batch.observations, masks=batch.masks, hidden_state=batch.hidden_states[0],
                           stochastic_output=True)
            actions_log_prob = self.actor.get_output_log_prob(batch.actions)
            values = self.critic(batch.observations, masks=batch.masks, hidden_state=batch.hidden_states[1])
            distribution_params = tuple(p[:original_batch_size] for p in self.actor.output_distribution_params)
            entropy = self.actor.output_entropy[:original_batch_size]

            if adaptive:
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

        tally.add("value", value_loss)
        tally.add("surrogate", surrogate_loss)
        tally.add("entropy", entropy.mean())
        for name, part in parts.items():
            tally.add(name, part)
        if self.kl_coef > 0.0:
            tally.add("kl_penalty", kl)
        if self.rnd:
            tally.add("rnd", rnd_loss)
        if self.symmetry:
            tally.add("symmetry", symmetry_loss)

    def _adapt_learning_rate(self, batch, distribution_params) -> None:
        """rsl-rl's KL-adaptive learning rate, on the acting head."""
        with torch.inference_mode():
            kl = self.actor.get_kl_divergence(batch.old_distribution_params, distribution_params)
            kl_mean = torch.mean(kl)
            if self.is_multi_gpu:
                torch.distributed.all_reduce(kl_mean, op=torch.distributed.ReduceOp.SUM)
                kl_mean /= self.gpu_world_size
            if self.device_rate is not None:
                self.device_rate.adapt(kl_mean, self.desired_kl, 0 if self.is_multi_gpu else None)
                return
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
