"""Temporal shrinking between the stages of a multi-stage PopSAN (the paper's eq. 1-2).

The paper writes I_2 = O_1 (.) Softmax(W Pop_mean^{O_1}) with W in R^{T_2 x T_1} and Pop_mean the
per-timestep mean of O_1 over neurons, and says the softmax makes "the probabilities allocated at
all time steps sum to 1". We read it as: each output timestep u is a convex combination of the
input timesteps, with per-sample weights

    p[b, t]        = (1/N) sum_n O[t, b, n]                 (B, T_in)
    alpha[b, u, t] = softmax over t of (W[u, t] * p[b, t])  (B, T_out, T_in), rows sum to 1
    I[u, b, n]     = sum_t alpha[b, u, t] * O[t, b, n]      (T_out, B, N), real-valued in [0, 1]

so W = 0 gives the plain mean over t at every output step (rate-preserving). Gradients flow to W
and to O through both the mixing and the population mean p.

`temporal_shrink` is the Warp fast path, `temporal_shrink_reference` the plain-torch oracle.
"""

from __future__ import annotations

import torch

from . import shrinking_kernels as sk
from .warp_interop import launch


def _check(spikes: torch.Tensor, weight: torch.Tensor) -> None:
    if spikes.dim() != 3:
        raise ValueError(f"temporal_shrink: spikes must be (T_in, B, N), got shape {tuple(spikes.shape)}")
    if weight.dim() != 2 or weight.shape[1] != spikes.shape[0]:
        raise ValueError(f"temporal_shrink: weight must be (T_out, {spikes.shape[0]}), got {tuple(weight.shape)}")
    if spikes.dtype != torch.float32 or weight.dtype != torch.float32:
        raise TypeError("temporal_shrink: spikes and weight must be float32")


class _TemporalShrink(torch.autograd.Function):
    @staticmethod
    def forward(ctx, spikes, weight):
        spikes = spikes.contiguous()
        weight = weight.contiguous()
        t_in, batch, n = spikes.shape
        t_out = weight.shape[0]
        dev = spikes.device
        pop_mean = torch.empty(batch, t_in, device=dev, dtype=spikes.dtype)
        alpha = torch.empty(batch, t_out, t_in, device=dev, dtype=spikes.dtype)
        mixed = torch.empty(t_out, batch, n, device=dev, dtype=spikes.dtype)
        launch(sk.population_mean, (batch, t_in), [spikes, pop_mean], dev)
        launch(sk.shrink_softmax, (batch, t_out), [weight, pop_mean, alpha], dev)
        launch(sk.shrink_mix_forward, (batch, n), [spikes, alpha, mixed], dev)
        ctx.save_for_backward(spikes, weight, pop_mean, alpha)
        return mixed

    @staticmethod
    def backward(ctx, grad_mixed):
        spikes, weight, pop_mean, alpha = ctx.saved_tensors
        t_in, batch, n = spikes.shape
        t_out = weight.shape[0]
        dev = spikes.device
        g = grad_mixed.contiguous()
        grad_alpha = torch.empty_like(alpha)
        grad_weight_terms = torch.empty_like(alpha)
        grad_pop_mean = torch.empty_like(pop_mean)
        grad_spikes = torch.empty_like(spikes)
        launch(sk.shrink_alpha_grad, (batch, t_out, t_in), [g, spikes, grad_alpha], dev)
        launch(sk.shrink_softmax_backward, batch,
               [weight, pop_mean, alpha, grad_alpha,
                grad_weight_terms, grad_pop_mean], dev)
        launch(sk.shrink_spikes_backward, (batch, n),
               [g, alpha, grad_pop_mean, grad_spikes], dev)
        grad_weight = grad_weight_terms.sum(dim=0) if ctx.needs_input_grad[1] else None
        return (grad_spikes if ctx.needs_input_grad[0] else None), grad_weight


def temporal_shrink(spikes: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """Shrink (T_in, B, N) stage outputs to (T_out, B, N) inputs of the next stage (Warp kernels)."""
    _check(spikes, weight)
    return _TemporalShrink.apply(spikes, weight)


def shrink_alpha_reference(spikes: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """The mixing weights alpha (B, T_out, T_in) of a shrink, rows summing to 1."""
    pop_mean = spikes.mean(dim=2).t()  # (B, T_in)
    return torch.softmax(weight.unsqueeze(0) * pop_mean.unsqueeze(1), dim=2)


def temporal_shrink_reference(spikes: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """Plain-torch temporal shrinking: I[u] = sum_t alpha[:, u, t, None] * O[t]."""
    _check(spikes, weight)
    alpha = shrink_alpha_reference(spikes, weight)
    return torch.stack([sum(alpha[:, u, t, None] * spikes[t] for t in range(spikes.shape[0]))
                        for u in range(weight.shape[0])])
