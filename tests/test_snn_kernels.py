"""Fused Warp kernels vs the PyTorch reference, and hand-computed spike trains."""

from __future__ import annotations

import math

import pytest
import torch
from snn_helpers import assert_grads_close, devices

import warp_snn
from warp_snn import LIFParams


@pytest.mark.parametrize("device", devices())
@pytest.mark.parametrize("timesteps", [1, 3, 5])
def test_lif_multistep_matches_reference(device, timesteps):
    torch.manual_seed(timesteps)
    x = (torch.randn(timesteps, 37, 29, device=device) * 0.6 + 0.3).requires_grad_(True)
    x_ref = x.detach().clone().requires_grad_(True)
    params = LIFParams()
    spikes = warp_snn.lif_multistep(x, params)
    spikes_ref = warp_snn.lif_multistep_reference(x_ref, params)
    assert torch.equal(spikes, spikes_ref)
    assert 0.05 < spikes.mean().item() < 0.95
    upstream = torch.randn_like(spikes)
    (spikes * upstream).sum().backward()
    (spikes_ref * upstream).sum().backward()
    assert_grads_close(x.grad, x_ref.grad, "dL/dx")
    assert x.grad.abs().sum() > 0


@pytest.mark.parametrize("device", devices())
def test_lif_custom_constants_match_reference(device):
    torch.manual_seed(1)
    params = LIFParams(current_decay=0.3, voltage_decay=0.9, threshold=0.8, surrogate_half_width=0.25)
    x = (torch.randn(4, 50, 8, device=device) * 0.7 + 0.4).requires_grad_(True)
    x_ref = x.detach().clone().requires_grad_(True)
    s, s_ref = warp_snn.lif_multistep(x, params), warp_snn.lif_multistep_reference(x_ref, params)
    assert torch.equal(s, s_ref)
    s.sum().backward()
    s_ref.sum().backward()
    assert_grads_close(x.grad, x_ref.grad, "dL/dx")


@pytest.mark.parametrize("device", devices())
def test_lif_hand_computed_train_with_hard_reset(device):
    # constant input 0.2: c = 0.2, 0.3, 0.35, 0.375, 0.3875
    # v1 = 0.2; v2 = 0.75*0.2 + 0.3 = 0.45; v3 = 0.75*0.45 + 0.35 = 0.6875 -> spike
    # v4 = 0.75*0.6875*(1-1) + 0.375 = 0.375 (carried voltage reset one step after the spike)
    # v5 = 0.75*0.375 + 0.3875 = 0.66875 -> spike
    x = torch.full((5, 1, 1), 0.2, device=device)
    spikes = warp_snn.lif_multistep(x)
    assert spikes.flatten().tolist() == [0.0, 0.0, 1.0, 0.0, 1.0]
    assert warp_snn.lif_multistep_reference(x).flatten().tolist() == [0.0, 0.0, 1.0, 0.0, 1.0]
    # a current above threshold at every step spikes at every step
    assert warp_snn.lif_multistep(torch.full((4, 1, 1), 0.6, device=device)).flatten().tolist() == [1.0] * 4
    # below 1/8 of the threshold the steady state (x / 0.5 / 0.25 = 8x) never crosses 0.5
    assert warp_snn.lif_multistep(torch.full((20, 1, 1), 0.06, device=device)).sum().item() == 0.0


def _obs_for_stimulation(a: float, mu: float, sigma: float) -> float:
    return mu + sigma * math.sqrt(-2.0 * math.log(a))


@pytest.mark.parametrize("device", devices())
def test_deterministic_encoder_firing_pattern(device):
    mean = torch.zeros(1, 3, device=device)
    std = torch.ones(1, 3, device=device)
    # one observation dimension read by three neurons of the same field
    cases = {1.0: [1, 1, 1, 1, 1, 1], 0.5: [0, 1, 0, 1, 0, 1], 0.3: [0, 0, 0, 1, 0, 0]}
    for a, expected in cases.items():
        obs = torch.tensor([[_obs_for_stimulation(a, 0.0, 1.0)]], device=device)
        spikes, stim = warp_snn.pop_encode(obs, mean, std, 6)
        assert stim[0, 0].item() == pytest.approx(a, abs=1e-6)
        assert spikes[:, 0, 0].tolist() == expected, a
        ref = warp_snn.pop_encode_reference(obs, mean, std, 6)
        assert ref[:, 0, 0].tolist() == expected


@pytest.mark.parametrize("device", devices())
@pytest.mark.parametrize("timesteps", [1, 3, 5])
def test_pop_encode_matches_reference_values_and_grads(device, timesteps):
    torch.manual_seed(10 + timesteps)
    obs = (torch.randn(33, 6, device=device) * 2).requires_grad_(True)
    mean = (torch.linspace(-5, 5, 10, device=device).repeat(6, 1)).requires_grad_(True)
    std = torch.empty(6, 10, device=device).uniform_(0.3, 1.5).requires_grad_(True)
    leaves = [obs, mean, std]
    refs = [t.detach().clone().requires_grad_(True) for t in leaves]
    spikes, _ = warp_snn.pop_encode(*leaves, timesteps)
    spikes_ref = warp_snn.pop_encode_reference(*refs, timesteps)
    assert torch.equal(spikes, spikes_ref)
    assert spikes.sum() > 0
    upstream = torch.randn_like(spikes)
    (spikes * upstream).sum().backward()
    (spikes_ref * upstream).sum().backward()
    for name, a, b in zip(("obs", "mean", "std"), leaves, refs):
        assert_grads_close(a.grad, b.grad, f"dL/d{name}")


@pytest.mark.parametrize("device", devices())
def test_bernoulli_encoder_rate_seed_and_gradient(device):
    mean = torch.zeros(1, 1, device=device, requires_grad=True)
    std = torch.ones(1, 1, device=device)
    a = 0.3
    obs = torch.full((4000, 1), _obs_for_stimulation(a, 0.0, 1.0), device=device)
    s1, _ = warp_snn.pop_encode(obs, mean, std, 50, bernoulli_seed=7)
    s2, _ = warp_snn.pop_encode(obs, mean, std, 50, bernoulli_seed=7)
    s3, _ = warp_snn.pop_encode(obs, mean, std, 50, bernoulli_seed=8)
    assert torch.equal(s1, s2)
    assert not torch.equal(s1, s3)
    # 200k draws: the rate is within 5 standard errors of A
    se = math.sqrt(a * (1 - a) / s1.numel())
    assert abs(s1.mean().item() - a) < 5 * se
    # independent across time: P(s_t = 1 and s_{t+1} = 1) ~ A^2
    both = (s1[1:] * s1[:-1]).mean().item()
    assert abs(both - a * a) < 0.01
    # straight-through: dL/dA = sum_t dL/ds_t, so d(sum s)/dmu = T * dA/dmu per sample
    s1.sum().backward()
    z = obs[0, 0].item()
    d_a_d_mu = a * z  # dA/dmu = A (o - mu) / sigma^2
    assert mean.grad.item() == pytest.approx(50 * 4000 * d_a_d_mu, rel=1e-4)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="the TF32 split runs on CUDA only")
def test_tf32_split_synapse_has_fp32_accuracy():
    from warp_snn.synapse import spike_linear

    torch.manual_seed(0)
    spikes = (torch.rand(4096, 480, device="cuda") < 0.2).float().requires_grad_(True)
    weight = (torch.randn(512, 480, device="cuda") * 0.05).requires_grad_(True)
    bias = torch.randn(512, device="cuda").requires_grad_(True)
    out = spike_linear(spikes, weight, bias, tf32_split=True)
    exact = torch.addmm(bias.double(), spikes.double(), weight.double().t())
    assert (out.double() - exact).abs().max() < 1e-5
    g = torch.randn_like(out)
    gs, gw, gb = torch.autograd.grad((out * g).sum(), [spikes, weight, bias])
    assert_grads_close(gs.double(), g.double() @ weight.double(), "dL/ds", rtol=1e-5)
    assert_grads_close(gw.double(), g.double().t() @ spikes.double(), "dL/dW", rtol=1e-5)


@pytest.mark.parametrize("device", devices())
def test_lif_inference_skips_voltages_and_gives_the_same_spikes(device):
    torch.manual_seed(3)
    x = torch.randn(5, 40, 16, device=device) * 0.6 + 0.3
    with torch.no_grad():
        fast = warp_snn.lif_multistep(x)
    train = warp_snn.lif_multistep(x.clone().requires_grad_(True))
    assert torch.equal(fast, train.detach())
    assert train.grad_fn is not None and fast.grad_fn is None
