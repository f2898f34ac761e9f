"""Shared helpers of the SNN tests: devices to run on, random spiking networks, comparisons."""

from __future__ import annotations

import torch

import warp_snn


def devices() -> list[str]:
    out = ["cpu"]
    if torch.cuda.is_available():
        out.append("cuda:0")
    return out


def randomised_popsan(obs_dim, act_dim, hidden, timesteps, device, seed=0, **kw) -> warp_snn.PopSAN:
    """A PopSAN whose random weights make every layer fire at a non-trivial rate."""
    torch.manual_seed(seed)
    model = warp_snn.PopSAN(obs_dim, act_dim, hidden_dims=hidden, timesteps=timesteps, device=device, **kw)
    with torch.no_grad():
        for synapse in model.synapses:
            fan_in = synapse.weight.shape[1]
            synapse.weight.normal_(0.0, 2.5 / fan_in**0.5)
            synapse.bias.uniform_(-0.2, 0.6)
        model.encoder_std.uniform_(0.3, 1.2)
        model.encoder_mean.add_(torch.randn_like(model.encoder_mean) * 0.3)
    return model


def assert_grads_close(a: torch.Tensor, b: torch.Tensor, name: str, rtol: float = 1e-4) -> None:
    scale = b.abs().max().clamp_min(1e-12)
    err = (a - b).abs().max()
    assert torch.isfinite(a).all(), f"{name}: non-finite gradient"
    assert err <= rtol * scale, f"{name}: max abs diff {err:.3e} > {rtol} x max |grad| {scale:.3e}"
