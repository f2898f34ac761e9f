"""Differentiable fused SNN operations: torch autograd Functions over the Warp kernels.

`pop_encode` and `lif_multistep` are the fast path of `PopSAN(backend="warp")`. The plain
PyTorch per-timestep reference they must match lives in `warp_snn.reference`.
"""

from __future__ import annotations

import torch

from . import encoder_kernels as ek
from . import lif_kernels as lk
from . import network_kernels as nk
from .params import LIFParams
from .warp_interop import launch


class _PopEncode(torch.autograd.Function):
    @staticmethod
    def forward(ctx, obs, mean, std, timesteps: int, threshold: float, bernoulli_seed):
        obs = obs.contiguous()
        mean = mean.contiguous()
        std = std.contiguous()
        batch, obs_dim = obs.shape
        pop = mean.shape[1]
        n = obs_dim * pop
        stimulation = torch.empty(batch, n, device=obs.device, dtype=obs.dtype)
        spikes = torch.empty(timesteps, batch, n, device=obs.device, dtype=obs.dtype)
        bernoulli = bernoulli_seed is not None
        inputs = [obs, mean, std, timesteps, threshold, int(bernoulli),
                  int(bernoulli_seed) if bernoulli else 0, stimulation, spikes]
        launch(ek.pop_encode_forward, (batch, obs_dim, pop), inputs, obs.device)
        ctx.carry = 0.0 if bernoulli else 1.0 - threshold
        ctx.save_for_backward(obs, mean, std, stimulation)
        ctx.timesteps = timesteps
        ctx.mark_non_differentiable(stimulation)
        ctx.set_materialize_grads(False)  # no zero tensor for the stimulation's (never used) gradient
        return spikes, stimulation

    @staticmethod
    def backward(ctx, grad_spikes, _grad_stimulation):
        if grad_spikes is None:
            return None, None, None, None, None, None
        obs, mean, std, stimulation = ctx.saved_tensors
        batch, obs_dim = obs.shape
        pop = mean.shape[1]
        grad_spikes = grad_spikes.contiguous()
        grad_mean_terms = torch.empty(batch, obs_dim, pop, device=obs.device, dtype=obs.dtype)
        grad_std_terms = torch.empty_like(grad_mean_terms)
        inputs = [obs, mean, std, stimulation, grad_spikes,
                  ctx.timesteps, ctx.carry, grad_mean_terms, grad_std_terms]
        launch(ek.pop_encode_backward, (batch, obs_dim, pop), inputs, obs.device)
        grad_obs = -grad_mean_terms.sum(dim=2) if ctx.needs_input_grad[0] else None
        grad_mean = grad_mean_terms.sum(dim=0) if ctx.needs_input_grad[1] else None
        grad_std = grad_std_terms.sum(dim=0) if ctx.needs_input_grad[2] else None
        return grad_obs, grad_mean, grad_std, None, None, None


def pop_encode(obs: torch.Tensor, mean: torch.Tensor, std: torch.Tensor, timesteps: int,
               threshold: float = 0.999, bernoulli_seed: int | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """Population-code `obs` (B, D) into spikes (T, B, D * P); also returns the stimulation A (B, D * P).

    `bernoulli_seed=None` gives the deterministic regular encoder, an int the seeded Bernoulli one.
    """
    return _PopEncode.apply(obs, mean, std, timesteps, threshold, bernoulli_seed)


class _LIFMultistep(torch.autograd.Function):
    @staticmethod
    def forward(ctx, synaptic_input, params: LIFParams):
        x = synaptic_input.contiguous()
        timesteps = x.shape[0]
        x2 = x.view(timesteps, -1)
        spikes = torch.empty_like(x2)
        store = bool(ctx.needs_input_grad[0])  # False in inference (no_grad) and for constant inputs
        voltage = torch.empty_like(x2) if store else torch.empty(1, 1, device=x.device, dtype=x.dtype)
        inputs = [x2, timesteps, params.current_decay, params.voltage_decay, params.threshold,
                  int(store), spikes, voltage]
        launch(lk.lif_multistep_forward, x2.shape[1], inputs, x.device)
        ctx.save_for_backward(voltage)
        ctx.params = params
        ctx.shape = x.shape
        return spikes.view(x.shape)

    @staticmethod
    def backward(ctx, grad_spikes):
        (voltage,) = ctx.saved_tensors
        p = ctx.params
        timesteps = voltage.shape[0]
        g = grad_spikes.contiguous().view(timesteps, -1)
        grad_input = torch.empty_like(g)
        # (T, M) is the (T x B, N) row layout of the network's kernel with B = 1, N = M
        unused = torch.empty(1, 1, device=g.device, dtype=g.dtype)
        inputs = [g, voltage, timesteps, p.current_decay, p.voltage_decay, p.threshold,
                  p.surrogate_half_width, 0.0, 0, grad_input, unused]
        launch(nk.lif_layer_backward, (1, g.shape[1]), inputs, g.device)
        return grad_input.view(ctx.shape), None


def lif_multistep(synaptic_input: torch.Tensor, params: LIFParams = LIFParams()) -> torch.Tensor:
    """Run the LIF recurrence over all T at once: input currents (T, ..., N) -> spikes of the same shape."""
    return _LIFMultistep.apply(synaptic_input, params)
