"""MultiStagePopSAN: warp backend == torch reference, stages, auxiliary heads, records."""

from __future__ import annotations

import pytest
import torch
from snn_helpers import assert_grads_close, devices, randomised_popsan

import warp_snn
from warp_snn.multistage import MultiStagePopSAN, default_stage_layers


def randomised_multistage(obs_dim, act_dim, hidden, stage_timesteps, device, seed=0, **kw) -> MultiStagePopSAN:
    """A MultiStagePopSAN whose random weights make every layer (and head) fire at a non-trivial rate."""
    torch.manual_seed(seed)
    model = MultiStagePopSAN(obs_dim, act_dim, hidden_dims=hidden, stage_timesteps=stage_timesteps,
                             device=device, **kw)
    with torch.no_grad():
        for synapse in [*model.synapses, *model.aux_synapses]:
            fan_in = synapse.weight.shape[1]
            synapse.weight.normal_(0.0, 2.5 / fan_in**0.5)
            synapse.bias.uniform_(-0.2, 0.6)
        for w in model.shrink_weights:
            w.normal_(0.0, 2.0)
        model.encoder_std.uniform_(0.3, 1.2)
        model.encoder_mean.add_(torch.randn_like(model.encoder_mean) * 0.3)
    return model


CONFIGS = [
    ((16, 12, 8), (3, 2, 1), None),
    ((20, 16), (4, 2), None),
    ((24, 12, 16), (5, 3), (2, 1)),
    ((24,), (3, 1), None),  # two stages, one hidden layer: the last stage is the output population alone
]


def _weighted_loss(means, act_dim, device):
    weights = torch.linspace(-1, 1, act_dim, device=device)
    return sum((k + 1) * (m * weights).sum() for k, m in enumerate(means))


@pytest.mark.parametrize("device", devices())
@pytest.mark.parametrize("hidden,stage_timesteps,stage_layers", CONFIGS)
@pytest.mark.parametrize("batch", [1, 33])
def test_warp_backend_matches_torch_reference(device, hidden, stage_timesteps, stage_layers, batch):
    model = randomised_multistage(7, 3, hidden, stage_timesteps, device, seed=batch + len(hidden),
                                  stage_layers=stage_layers)
    obs = torch.randn(batch, 7, device=device) * 2.0
    params = list(model.parameters())

    model.backend = "warp"
    means = model.forward_all(obs)
    layers = list(model._last_layers)
    inputs = list(model._last_stage_inputs)
    grads = torch.autograd.grad(_weighted_loss(means, 3, device), params)
    model.backend = "torch"
    means_ref = model.forward_all(obs)
    grads_ref = torch.autograd.grad(_weighted_loss(means_ref, 3, device), params)

    assert len(means) == len(stage_timesteps)
    for name, s, s_ref in zip(model.layer_names, layers, model._last_layers):
        assert s.shape[0] == model.layer_timesteps[name]
        assert torch.equal(s, s_ref), f"spikes of {name} differ"
        if batch > 1 and name != "encoder":
            assert 0.02 < s.mean().item() < 0.98, f"{name} fires at a degenerate rate"
    for x, x_ref in zip(inputs, model._last_stage_inputs):
        torch.testing.assert_close(x, x_ref, rtol=1e-5, atol=1e-6)
    for m, m_ref in zip(means, means_ref):
        torch.testing.assert_close(m, m_ref, rtol=0, atol=1e-5)
    for (name, _), g, g_ref in zip(model.named_parameters(), grads, grads_ref):
        assert_grads_close(g, g_ref, name)
    shrink_grads = [g for (n, _), g in zip(model.named_parameters(), grads) if n.startswith("shrink")]
    if batch > 1:
        assert all(g.abs().sum() > 0 for g in shrink_grads)


def test_single_stage_equals_popsan():
    popsan = randomised_popsan(6, 2, (16, 8), 4, "cpu", seed=3)
    multi = MultiStagePopSAN(6, 2, hidden_dims=(16, 8), stage_timesteps=(4,))
    assert multi.stage_layers == (2,) and not multi.has_aux_heads
    multi.load_state_dict(popsan.state_dict())
    obs = torch.randn(20, 6) * 2
    torch.testing.assert_close(multi(obs), popsan(obs), rtol=0, atol=1e-6)
    for s, s_ref in zip(multi._last_layers, popsan._last_spikes):
        assert torch.equal(s, s_ref)


def test_stage_split_and_shapes():
    assert default_stage_layers(3, 3) == (1, 1, 1)
    assert default_stage_layers(3, 2) == (2, 1)
    assert default_stage_layers(5, 3) == (2, 2, 1)
    model = MultiStagePopSAN(48, 12)
    assert model.stage_timesteps == (3, 2, 1) and model.stage_layers == (1, 1, 1)
    assert model.synapse_stage == (0, 1, 2, 2)  # hidden0 | hidden1 | hidden2 + output
    assert [tuple(w.shape) for w in model.shrink_weights] == [(2, 3), (1, 2)]
    assert all(torch.all(w == 0) for w in model.shrink_weights)
    assert [tuple(s.weight.shape) for s in model.aux_synapses] == [(120, 512), (120, 256)]
    assert model.layer_timesteps == {"encoder": 3, "hidden0": 3, "hidden1": 2, "hidden2": 1, "output": 1,
                                     "stage1_input": 2, "stage2_input": 1}
    assert MultiStagePopSAN(4, 2, hidden_dims=(8,), stage_timesteps=(3, 1)).stage_layers == (1, 0)


def test_heads_run_only_when_training_with_autograd():
    model = randomised_multistage(5, 2, (12, 10, 8), (3, 2, 1), "cpu")
    obs = torch.randn(4, 5)
    model.train()
    final = model(obs)
    assert len(model.head_means) == 3 and model.head_means[-1] is final
    with torch.no_grad():
        model(obs)
    assert len(model.head_means) == 1
    model.eval()
    model(obs)
    assert len(model.head_means) == 1
    means = model.forward_all(obs)
    assert len(means) == 3 and all(m.shape == (4, 2) for m in means)
    torch.testing.assert_close(means[-1], final)
    # the final mean does not depend on the heads' parameters
    aux_params = [*model.aux_synapses.parameters(), *model.aux_decoder_weights, *model.aux_decoder_biases]
    grads = torch.autograd.grad(means[-1].sum(), aux_params, allow_unused=True)
    assert all(g is None for g in grads)
    # a head's loss reaches the shared earlier stages and its own parameters
    g_head = torch.autograd.grad(means[0].sum(), [model.synapses[0].weight, model.aux_synapses[0].weight])
    assert all(g.abs().sum() > 0 for g in g_head)


def test_no_aux_heads_option():
    model = MultiStagePopSAN(5, 2, hidden_dims=(8, 8), stage_timesteps=(2, 1), aux_heads=False)
    assert not model.has_aux_heads and len(model.aux_synapses) == 0
    assert len(model.forward_all(torch.randn(3, 5))) == 1
    assert not any(n.startswith("aux") for n, _ in model.named_parameters())


def test_rates_use_each_stage_timesteps():
    model = randomised_multistage(6, 2, (16, 8), (4, 2), "cpu")
    obs = torch.randn(10, 6)
    model(obs)
    counts = model.spike_counts()
    assert list(counts) == ["encoder", "hidden0", "hidden1", "output", "stage1_input"]
    rates = model.firing_rates()
    assert rates["hidden0"].item() == pytest.approx(counts["hidden0"].item() / (4 * 10 * 16))
    assert rates["hidden1"].item() == pytest.approx(counts["hidden1"].item() / (2 * 10 * 8))
    assert rates["stage1_input"].item() == pytest.approx(model._last_stage_inputs[0].mean().item(), rel=1e-5)
    model.start_spike_accumulation()
    model(obs)
    model(obs[:5])
    acc = model.accumulated_firing_rates()
    total = counts["output"].item() + model.spike_counts()["output"].item()
    assert acc["output"] == pytest.approx(total / (15 * 2 * 20))


@pytest.mark.parametrize("backend", ["warp", "torch"])
def test_bernoulli_mode_is_seed_reproducible(backend):
    def run(seed):
        model = randomised_multistage(6, 2, (16, 8), (3, 2), "cpu", encoding="bernoulli", backend=backend)
        model.seed = seed
        model(torch.randn(30, 6, generator=torch.Generator().manual_seed(3)))
        return model._last_layers[0]

    assert torch.equal(run(1), run(1))
    assert not torch.equal(run(1), run(2))


def test_bad_arguments_raise_clear_errors():
    with pytest.raises(ValueError, match="stage_timesteps"):
        MultiStagePopSAN(4, 2, stage_timesteps=(3, 0))
    with pytest.raises(ValueError, match="stage_timesteps"):
        MultiStagePopSAN(4, 2, stage_timesteps=())
    with pytest.raises(ValueError, match="hidden layers"):
        MultiStagePopSAN(4, 2, hidden_dims=(8,), stage_timesteps=(3, 2, 1))
    with pytest.raises(ValueError, match="stage_layers"):
        MultiStagePopSAN(4, 2, hidden_dims=(8, 8, 8), stage_layers=(1, 1))
    with pytest.raises(ValueError, match="stage_layers"):
        MultiStagePopSAN(4, 2, hidden_dims=(8, 8, 8), stage_layers=(0, 2, 1))
    with pytest.raises(ValueError, match="backend"):
        MultiStagePopSAN(4, 2, backend="cuda-magic")
    model = MultiStagePopSAN(4, 2, hidden_dims=(8, 8), stage_timesteps=(2, 1))
    with pytest.raises(ValueError, match=r"shape \(batch, 4\)"):
        model(torch.zeros(3, 5))
    with pytest.raises(ValueError, match="NaN or inf"):
        model(torch.full((2, 4), float("nan")))
    with pytest.raises(RuntimeError, match="no forward"):
        model.spike_counts()


def test_exported_from_package():
    assert warp_snn.MultiStagePopSAN is MultiStagePopSAN


@pytest.mark.parametrize("hidden,stage_timesteps,stage_layers", CONFIGS)
def test_inference_export_matches_module_and_scripts(hidden, stage_timesteps, stage_layers):
    from warp_snn.multistage_export import MultiStagePopSANInference

    model = randomised_multistage(7, 3, hidden, stage_timesteps, "cpu", seed=4, stage_layers=stage_layers)
    obs = torch.randn(32, 7) * 2
    with torch.no_grad():
        expected = model(obs)
        exported = MultiStagePopSANInference(model)
        assert not any("aux" in n for n, _ in exported.named_parameters())
        torch.testing.assert_close(exported(obs), expected, rtol=0, atol=1e-6)
        scripted = torch.jit.script(exported)
        torch.testing.assert_close(scripted(obs), expected, rtol=0, atol=1e-6)
