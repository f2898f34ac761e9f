"""PopSAN(weight_tf32=True): synapses computing with TF32-rounded weights, on every backend and path."""

from __future__ import annotations

import pytest
import torch
from snn_helpers import assert_grads_close, devices, randomised_popsan

from warp_snn.graph_training import TrainingGraphs
from warp_snn.synapse import split_tf32


def _rounded_copy(model):
    """A plain PopSAN (weight_tf32 off) whose synaptic weights are the TF32-rounded ones of `model`."""
    plain = randomised_popsan(model.obs_dim, model.act_dim, model.hidden_dims, model.timesteps,
                              model.encoder_mean.device)
    plain.load_state_dict(model.state_dict())
    with torch.no_grad():
        for synapse in plain.synapses:
            synapse.weight.copy_(split_tf32(synapse.weight)[0])
    return plain


def _action_and_grads(model, obs, weights):
    model.zero_grad(set_to_none=True)
    action = model(obs)
    (action * weights).sum().backward()
    return action.detach().clone(), [p.grad.clone() for p in model.parameters()]


def _random_weights(shape, device):
    return torch.randn(shape, generator=torch.Generator().manual_seed(11)).to(device)


@pytest.mark.parametrize("device", devices())
@pytest.mark.parametrize("hidden", [(32, 16), ()])
def test_it_computes_the_network_of_the_rounded_weights_with_straight_through_gradients(device, hidden):
    """Same spikes and actions as a plain network holding the rounded weights, and the same gradients (the
    rounding passes them straight through), on the warp backend and on the torch reference; on CUDA at a
    PPO-minibatch size too, where the backward takes the exact split of dL/dc."""
    batch = 16384 if device.startswith("cuda") else 257
    model = randomised_popsan(9, 4, hidden, 5, device, seed=2, weight_tf32=True)
    assert any(not torch.equal(s.weight, split_tf32(s.weight)[0]) for s in model.synapses)
    plain = _rounded_copy(model)
    obs = torch.randn(batch, 9, device=device) * 2
    weights = _random_weights((batch, 4), device)
    cpu = device == "cpu"
    for backend in ("warp", "torch"):
        model.backend = plain.backend = backend
        action, grads = _action_and_grads(model, obs, weights)
        action_plain, grads_plain = _action_and_grads(plain, obs, weights)
        for s, s_plain in zip(model._last_spikes, plain._last_spikes):
            s = s if isinstance(s, torch.Tensor) else torch.stack(s)
            s_plain = s_plain if isinstance(s_plain, torch.Tensor) else torch.stack(s_plain)
            assert torch.equal(s, s_plain), backend
        torch.testing.assert_close(action, action_plain, rtol=0, atol=0 if cpu else 1e-6)
        for (name, _), g, g_plain in zip(model.named_parameters(), grads, grads_plain, strict=True):
            if cpu:  # the same fp32 arithmetic on the same numbers
                assert torch.equal(g, g_plain), f"{backend}: {name}"
            else:
                assert_grads_close(g, g_plain, f"{backend}: {name}", rtol=1e-4)
        if cpu:  # ... which the unrounded weights do not give: the comparison above can fail
            model.weight_tf32 = False
            _, grads_unrounded = _action_and_grads(model, obs, weights)
            model.weight_tf32 = True
            assert any(not torch.equal(g, g_u) for g, g_u in zip(grads, grads_unrounded)), backend


@pytest.mark.parametrize("device", devices())
def test_warp_backend_matches_the_torch_reference(device):
    model = randomised_popsan(9, 4, (24, 16), 3, device, seed=5, weight_tf32=True)
    obs = torch.randn(129, 9, device=device) * 2
    weights = _random_weights((129, 4), device)
    results = {}
    for backend in ("warp", "torch"):
        model.backend = backend
        results[backend] = _action_and_grads(model, obs, weights)
    (action, grads), (action_ref, grads_ref) = results["warp"], results["torch"]
    torch.testing.assert_close(action, action_ref, rtol=0, atol=1e-5)
    for (name, _), g, g_ref in zip(model.named_parameters(), grads, grads_ref, strict=True):
        assert_grads_close(g, g_ref, name)


def test_the_optimizer_keeps_stepping_the_fp32_weights():
    """A step below TF32's resolution changes the fp32 weight, not (yet) the one the network uses; enough of
    them do: quantisation-aware training, not a rounding of the weights themselves."""
    model = randomised_popsan(6, 2, (16,), 3, "cpu", seed=1, weight_tf32=True)
    weight = model.synapses[0].weight
    before = weight.detach().clone()
    used_before = model.synapse_weights()[0].clone()
    with torch.no_grad():
        weight.add_(before.abs() * 2.0**-14)  # under half a TF32 step of each weight
    assert not torch.equal(weight, before)
    changed_now = (model.synapse_weights()[0] != used_before).float().mean()
    with torch.no_grad():
        for _ in range(15):
            weight.add_(before.abs() * 2.0**-14)
    changed_later = (model.synapse_weights()[0] != used_before).float().mean()
    assert changed_now < 0.5 < changed_later


def test_graphed_training_matches_eager():
    model = randomised_popsan(9, 4, (32, 16), 5, "cpu", seed=3, weight_tf32=True)
    obs = torch.randn(65, 9) * 2
    weights = _random_weights((65, 4), "cpu")
    eager_action, eager = _action_and_grads(model, obs, weights)
    model.graph_training = True
    model._training_graphs = TrainingGraphs(emulate=True)
    for _ in range(2):
        action, graphed = _action_and_grads(model, obs, weights)
        torch.testing.assert_close(action, eager_action, rtol=0, atol=1e-6)
        for g, g_eager in zip(graphed, eager, strict=True):
            torch.testing.assert_close(g, g_eager, rtol=1e-5, atol=1e-6)


def test_exports_carry_the_rounded_weights():
    from warp_snn.export import PopSANInference
    from warp_snn.nir_export import to_nir

    model = randomised_popsan(9, 4, (32, 16), 5, "cpu", seed=7, weight_tf32=True)
    obs = torch.randn(300, 9) * 2
    inference = PopSANInference(model)
    with torch.no_grad():
        action = model(obs)
        exported = inference(obs)
    torch.testing.assert_close(exported, action, rtol=0, atol=1e-6)
    for synapse, used, raw in zip(inference.synapses, model.synapse_weights(), model.synapses, strict=True):
        assert torch.equal(synapse.weight, used) and not torch.equal(synapse.weight, raw.weight)
    graph = to_nir(model)
    for index, weight in enumerate(model.synapse_weights()):
        layer = model.layer_names[index + 1]
        assert torch.equal(torch.as_tensor(graph.nodes[f"fc_{layer}"].weight), weight)


def test_weight_tf32_reaches_the_single_stage_actor_from_the_training_config():
    from tasks.cli import parse_train_args
    from tasks.trainer import rsl_rl_config

    train, _ = parse_train_args(["task=a1_flat", "device=cpu", "policy.weight_tf32=true"])
    assert rsl_rl_config(train)["actor"]["weight_tf32"] is True
    train, _ = parse_train_args(["task=a1_flat", "device=cpu", "stages=2", "policy.weight_tf32=true"])
    assert "weight_tf32" not in rsl_rl_config(train)["actor"]
