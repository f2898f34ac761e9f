"""Plain PyTorch per-timestep reference of PopSAN: the semantics the fused kernels must match.

Written the way the PopSAN code runs (Tang et al. 2020; the paper's rsl_rl actor): a Python
loop over T in which every layer advances one step in lock-step, with autograd through the
straight-through encoder spikes and the rectangular LIF surrogate. It is the test oracle and
the benchmark baseline.
"""

from __future__ import annotations

import torch

from .params import LIFParams


class _StraightThroughSpike(torch.autograd.Function):
    """[v > threshold] forward, identity backward (the encoder's pseudo-gradient)."""

    @staticmethod
    def forward(ctx, v, threshold: float):
        return (v > threshold).to(v.dtype)

    @staticmethod
    def backward(ctx, grad):
        return grad, None


class _StraightThroughBernoulli(torch.autograd.Function):
    @staticmethod
    def forward(ctx, a, generator):
        return torch.bernoulli(a, generator=generator)

    @staticmethod
    def backward(ctx, grad):
        return grad, None


class _RectangularSurrogateSpike(torch.autograd.Function):
    """[v > threshold] forward; dO/dv = [|v - threshold| < half_width] backward."""

    @staticmethod
    def forward(ctx, v, threshold: float, half_width: float):
        ctx.save_for_backward(v)
        ctx.threshold, ctx.half_width = threshold, half_width
        return (v > threshold).to(v.dtype)

    @staticmethod
    def backward(ctx, grad):
        (v,) = ctx.saved_tensors
        window = ((v - ctx.threshold).abs() < ctx.half_width).to(grad.dtype)
        return grad * window, None, None


def gaussian_stimulation(obs: torch.Tensor, mean: torch.Tensor, std: torch.Tensor) -> torch.Tensor:
    """A = exp(-(o - mu)^2 / (2 sigma^2)), (B, D) x (D, P) -> (B, D * P)."""
    z = (obs.unsqueeze(-1) - mean) / std
    return torch.exp(-0.5 * z * z).flatten(1)


def pop_encode_reference(obs, mean, std, timesteps: int, threshold: float = 0.999,
                         generator: torch.Generator | None = None) -> torch.Tensor:
    """Encoder spikes (T, B, D * P): deterministic regular trains, or Bernoulli when `generator` is given."""
    a = gaussian_stimulation(obs, mean, std)
    spikes = []
    v = torch.zeros_like(a)
    for _ in range(timesteps):
        if generator is None:
            v = v + a
            s = _StraightThroughSpike.apply(v, threshold)
            v = v - s * threshold
        else:
            s = _StraightThroughBernoulli.apply(a, generator)
        spikes.append(s)
    return torch.stack(spikes)


class LIFState:
    """Single-step state of one current-based LIF layer (current, voltage, last spikes)."""

    def __init__(self, like: torch.Tensor):
        self.current = torch.zeros_like(like)
        self.voltage = torch.zeros_like(like)
        self.spikes = torch.zeros_like(like)

    def step(self, synaptic_input: torch.Tensor, p: LIFParams) -> torch.Tensor:
        self.current = p.current_decay * self.current + synaptic_input
        self.voltage = p.voltage_decay * self.voltage * (1.0 - self.spikes) + self.current
        self.spikes = _RectangularSurrogateSpike.apply(self.voltage, p.threshold, p.surrogate_half_width)
        return self.spikes


def lif_multistep_reference(synaptic_input: torch.Tensor, params: LIFParams = LIFParams()) -> torch.Tensor:
    """Per-timestep loop over precomputed input currents (T, ..., N) -> spikes (T, ..., N)."""
    state = LIFState(synaptic_input[0])
    return torch.stack([state.step(x_t, params) for x_t in synaptic_input])


def spiking_mlp_reference(encoder_spikes: torch.Tensor, synapses, params: LIFParams) -> list[list[torch.Tensor]]:
    """Lock-step loop: at step t every layer receives the previous layer's spikes of the same t.

    Returns, per layer, the list of its T spike tensors.
    """
    states: list[LIFState | None] = [None] * len(synapses)
    per_layer: list[list[torch.Tensor]] = [[] for _ in synapses]
    for s_t in encoder_spikes:
        x = s_t
        for index, layer in enumerate(synapses):
            current = layer(x)
            if states[index] is None:
                states[index] = LIFState(current)
            x = states[index].step(current, params)
            per_layer[index].append(x)
    return per_layer
