"""Temporal-shrinking kernels vs the torch reference, and hand-computed mixes."""

from __future__ import annotations

import math

import pytest
import torch
from snn_helpers import assert_grads_close, devices

from warp_snn.shrinking import shrink_alpha_reference, temporal_shrink, temporal_shrink_reference


@pytest.mark.parametrize("device", devices())
@pytest.mark.parametrize("t_in,t_out", [(3, 2), (2, 1), (5, 3), (1, 1), (2, 4)])
@pytest.mark.parametrize("binary", [True, False])
def test_shrink_matches_reference_values_and_grads(device, t_in, t_out, binary):
    torch.manual_seed(10 * t_in + t_out)
    shape = (t_in, 37, 23)
    x = (torch.rand(shape, device=device) < 0.3).float() if binary else torch.rand(shape, device=device)
    spikes = x.requires_grad_(True)
    weight = (torch.randn(t_out, t_in, device=device) * 3.0).requires_grad_(True)
    spikes_ref = spikes.detach().clone().requires_grad_(True)
    weight_ref = weight.detach().clone().requires_grad_(True)

    out = temporal_shrink(spikes, weight)
    out_ref = temporal_shrink_reference(spikes_ref, weight_ref)
    assert out.shape == (t_out, 37, 23)
    torch.testing.assert_close(out, out_ref, rtol=1e-5, atol=1e-6)

    upstream = torch.randn_like(out)
    (out * upstream).sum().backward()
    (out_ref * upstream).sum().backward()
    assert_grads_close(spikes.grad, spikes_ref.grad, "dL/dO")
    assert_grads_close(weight.grad, weight_ref.grad, "dL/dW")
    if t_in > 1:
        assert weight.grad.abs().sum() > 0


def test_zero_weight_gives_the_uniform_mean_over_time():
    torch.manual_seed(0)
    spikes = (torch.rand(3, 5, 7) < 0.4).float()
    out = temporal_shrink(spikes, torch.zeros(2, 3))
    expected = spikes.mean(dim=0).expand(2, 5, 7)
    torch.testing.assert_close(out, expected, rtol=0, atol=1e-7)


def test_hand_computed_mix():
    # O[0] = [1, 1], O[1] = [1, 0] -> p = [1, 0.5]; W = [[ln 4, 2 ln 2], [0, 2 ln 3]]
    # row 0: z = [ln 4, ln 2] -> alpha = [2/3, 1/3];  I[0] = 2/3 [1, 1] + 1/3 [1, 0] = [1, 2/3]
    # row 1: z = [0, ln 3]    -> alpha = [1/4, 3/4];  I[1] = [1, 1/4]
    spikes = torch.tensor([[[1.0, 1.0]], [[1.0, 0.0]]])
    weight = torch.tensor([[math.log(4.0), 2 * math.log(2.0)], [0.0, 2 * math.log(3.0)]])
    alpha = shrink_alpha_reference(spikes, weight)
    torch.testing.assert_close(alpha[0], torch.tensor([[2 / 3, 1 / 3], [1 / 4, 3 / 4]]))
    expected = torch.tensor([[[1.0, 2 / 3]], [[1.0, 1 / 4]]])
    torch.testing.assert_close(temporal_shrink(spikes, weight), expected, rtol=0, atol=1e-6)
    torch.testing.assert_close(temporal_shrink_reference(spikes, weight), expected, rtol=0, atol=1e-6)


def test_hand_computed_weight_gradient():
    # one sample, N = 1, T_in = 2, T_out = 1, W = 0: alpha = [1/2, 1/2], p = O.
    # L = I = a0 o0 + a1 o1 with o = [1, 0]: dL/da = [1, 0], dz = a (g - <a, g>) = [1/4, -1/4]
    # dL/dW = dz * p = [1/4, 0]; dL/do_t = a_t + dz_t W_t / N = [1/2, 1/2]
    spikes = torch.tensor([[[1.0]], [[0.0]]], requires_grad=True)
    weight = torch.zeros(1, 2, requires_grad=True)
    temporal_shrink(spikes, weight).sum().backward()
    torch.testing.assert_close(weight.grad, torch.tensor([[0.25, 0.0]]))
    torch.testing.assert_close(spikes.grad.flatten(), torch.tensor([0.5, 0.5]))


def test_rows_are_convex_combinations():
    torch.manual_seed(1)
    spikes = (torch.rand(4, 9, 11) < 0.5).float()
    weight = torch.randn(2, 4) * 5
    alpha = shrink_alpha_reference(spikes, weight)
    torch.testing.assert_close(alpha.sum(dim=2), torch.ones(9, 2))
    out = temporal_shrink(spikes, weight)
    assert out.min() >= 0.0 and out.max() <= 1.0 + 1e-6
    # a neuron that never fires gets 0, one that always fires gets 1
    spikes[:, :, 0] = 0.0
    spikes[:, :, 1] = 1.0
    out = temporal_shrink(spikes, weight)
    assert torch.all(out[:, :, 0] == 0.0)
    torch.testing.assert_close(out[:, :, 1], torch.ones(2, 9))


def test_shape_errors():
    with pytest.raises(ValueError, match="T_in, B, N"):
        temporal_shrink(torch.zeros(3, 4), torch.zeros(2, 3))
    with pytest.raises(ValueError, match=r"\(T_out, 3\)"):
        temporal_shrink(torch.zeros(3, 4, 5), torch.zeros(2, 2))
    with pytest.raises(TypeError, match="float32"):
        temporal_shrink(torch.zeros(3, 4, 5, dtype=torch.float64), torch.zeros(2, 3, dtype=torch.float64))
