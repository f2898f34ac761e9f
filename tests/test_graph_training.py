"""PopSAN(graph_training=True): training forward and backward replayed from CUDA graphs == the eager path."""

from __future__ import annotations

import pytest
import torch
from snn_helpers import randomised_popsan

from warp_snn.graph_training import TrainingGraphs

# "cpu": the same plumbing (static buffers, generations, gradient hand-off) with EmulatedGraphs standing in for
# the CUDA graphs, so CI checks it too; "cuda:0": real captures
DEVICES = ["cpu", pytest.param("cuda:0", marks=pytest.mark.skipif(not torch.cuda.is_available(),
                                                                  reason="needs CUDA"))]


def _graphed(model):
    model.graph_training = True
    if model.decoder_bias.device.type == "cpu":
        model._training_graphs = TrainingGraphs(emulate=True)
    return model


def _grads(model, obs, weights):
    model.zero_grad(set_to_none=True)
    action = model(obs)
    (action * weights).sum().backward()
    return action.detach().clone(), {n: p.grad.clone() for n, p in model.named_parameters()}


def _assert_same(a, b):
    for name in a:
        torch.testing.assert_close(a[name], b[name], rtol=1e-5, atol=1e-6, msg=name)


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("hidden", [(32, 16), (48,)])
def test_graphed_training_step_matches_eager_and_follows_parameter_updates(device, hidden):
    model = randomised_popsan(9, 4, hidden, 5, device, seed=3)
    obs = torch.randn(257, 9, device=device) * 2
    weights = torch.randn(257, 4, device=device)
    eager_action, eager = _grads(model, obs, weights)
    _graphed(model)
    for _ in range(2):  # the capture, then a replay
        action, graphed = _grads(model, obs, weights)
        torch.testing.assert_close(action, eager_action, rtol=0, atol=1e-6)
        _assert_same(graphed, eager)
    assert len(model._training_graphs) == 1
    new_obs = obs.flip(0) * 0.7  # new inputs and an in-place parameter update, as an optimizer step does
    with torch.no_grad():
        for p in model.parameters():
            p.add_(0.05 * torch.randn_like(p))
    _, graphed = _grads(model, new_obs, weights)
    model.graph_training = False
    _, eager = _grads(model, new_obs, weights)
    _assert_same(graphed, eager)
    assert len(model._training_graphs) == 1


@pytest.mark.parametrize("device", DEVICES)
def test_a_stale_forward_is_recomputed_and_gradients_accumulate(device):
    """Two training forwards of one shape before the first's backward: the second replay overwrote the buffers
    the first's backward would read, so that backward recomputes eagerly. Gradients of two backwards add up
    (the graph's static gradient buffers are handed on as copies)."""
    model = randomised_popsan(9, 4, (32, 16), 3, device, seed=5)
    obs_a, obs_b = torch.randn(2, 64, 9, device=device) * 2
    weights = torch.randn(64, 4, device=device)
    _, eager_a = _grads(model, obs_a, weights)
    _, eager_b = _grads(model, obs_b, weights)
    _graphed(model)
    model.zero_grad(set_to_none=True)
    first = model(obs_a)
    second = model(obs_b)
    (first * weights).sum().backward()
    _assert_same({n: p.grad for n, p in model.named_parameters()}, eager_a)
    (second * weights).sum().backward()  # the latest replay: from the graph, added to the first's gradients
    _assert_same({n: p.grad for n, p in model.named_parameters()},
                 {n: eager_a[n] + eager_b[n] for n in eager_a})


@pytest.mark.parametrize("device", DEVICES)
def test_observation_gradients_and_no_grad_calls_take_the_eager_path(device):
    model = _graphed(randomised_popsan(9, 4, (32, 16), 5, device, seed=7))
    obs = torch.randn(33, 9, device=device, requires_grad=True)
    model(obs).sum().backward()
    assert obs.grad is not None and len(model._training_graphs) == 0
    with torch.no_grad():
        model(obs)
    assert len(model._training_graphs) == 0


def test_graph_training_without_cuda_runs_eagerly():
    model = randomised_popsan(9, 4, (32, 16), 5, "cpu", seed=11)
    obs, weights = torch.randn(17, 9) * 2, torch.randn(17, 4)
    eager_action, eager = _grads(model, obs, weights)
    model.graph_training = True
    action, graphed = _grads(model, obs, weights)
    assert torch.equal(action, eager_action) and len(model._training_graphs) == 0
    _assert_same(graphed, eager)


def test_readout_only_training_runs_eagerly():
    """With only the decoder trainable (`policy.frozen=[encoder,synapses]`) the eager backward is the readout's
    alone, so no graph is captured; training a synapse again captures one."""
    model = _graphed(randomised_popsan(9, 4, (32, 16), 5, "cpu", seed=7))
    obs, weights = torch.randn(33, 9) * 2, torch.randn(33, 4)
    for name, param in model.named_parameters():
        param.requires_grad_(name.startswith("decoder_"))
    (model(obs) * weights).sum().backward()
    assert len(model._training_graphs) == 0 and model.decoder_weight.grad is not None
    model.synapses[1].weight.requires_grad_(True)
    (model(obs) * weights).sum().backward()
    assert len(model._training_graphs) == 1


def test_benchmark_mismatch_check_of_the_graphs_reads_zero_when_they_agree():
    from warp_snn.benchmark import graph_mismatch

    model = randomised_popsan(9, 4, (32, 16), 5, "cpu", seed=5)
    model._training_graphs = TrainingGraphs(emulate=True)
    obs, weights = torch.randn(64, 9) * 2, torch.randn(64, 4)
    actions, grads = graph_mismatch(model, obs, weights)
    assert actions <= 1e-6 and grads <= 1e-5 and model.graph_training is False
    assert len(model._training_graphs) == 1  # the graphed path did run
