"""PopSAN module: warp backend == torch reference backend, validation, spike records."""

from __future__ import annotations

import pytest
import torch
from snn_helpers import assert_grads_close, devices, randomised_popsan

import warp_snn

WIDTHS = [(32, 16), (48,), (20, 24, 16), ()]


def _layer_spikes(model) -> list[torch.Tensor]:
    return [l if isinstance(l, torch.Tensor) else torch.stack(l) for l in model._last_spikes]


@pytest.mark.parametrize("device", devices())
@pytest.mark.parametrize("timesteps", [1, 3, 5])
@pytest.mark.parametrize("hidden", WIDTHS)
@pytest.mark.parametrize("batch", [1, 257])
def test_warp_backend_matches_torch_reference(device, timesteps, hidden, batch):
    model = randomised_popsan(9, 4, hidden, timesteps, device, seed=timesteps + batch)
    obs = torch.randn(batch, 9, device=device) * 2.0
    obs_ref = obs.clone().requires_grad_(True)
    obs = obs.requires_grad_(True)

    model.backend = "warp"
    action = model(obs)
    spikes = _layer_spikes(model)
    grads_warp = torch.autograd.grad((action * torch.linspace(-1, 1, 4, device=device)).sum(),
                                     [obs, *model.parameters()])
    model.backend = "torch"
    action_ref = model(obs_ref)
    spikes_ref = _layer_spikes(model)
    grads_ref = torch.autograd.grad((action_ref * torch.linspace(-1, 1, 4, device=device)).sum(),
                                    [obs_ref, *model.parameters()])

    for name, s, s_ref in zip(model.layer_names, spikes, spikes_ref):
        assert torch.equal(s, s_ref), f"spikes of {name} differ"
    if batch > 1:
        # at T = 1 the regular encoder fires only where A > 0.999, so check it from T = 3 on
        checked = zip(model.layer_names, spikes) if timesteps > 1 else zip(model.layer_names[1:], spikes[1:])
        for name, s in checked:
            assert 0.02 < s.mean().item() < 0.98, f"{name} fires at a degenerate rate"
    torch.testing.assert_close(action, action_ref, rtol=0, atol=1e-5)
    names = ["obs", *(n for n, _ in model.named_parameters())]
    for name, g, g_ref in zip(names, grads_warp, grads_ref):
        assert_grads_close(g, g_ref, name)


def test_backends_share_state_dict():
    a = warp_snn.PopSAN(5, 2, hidden_dims=(8,), backend="warp")
    b = warp_snn.PopSAN(5, 2, hidden_dims=(8,), backend="torch")
    assert list(a.state_dict()) == list(b.state_dict())
    b.load_state_dict(a.state_dict())
    obs = torch.randn(3, 5)
    torch.testing.assert_close(a(obs), b(obs), rtol=0, atol=1e-6)


def test_default_initialisation_follows_the_paper():
    model = warp_snn.PopSAN(48, 12)
    assert model.hidden_dims == (512, 256, 128) and model.pop_dim == 10 and model.timesteps == 5
    torch.testing.assert_close(model.encoder_mean[0], torch.linspace(-5, 5, 10))
    assert torch.allclose(model.encoder_std, torch.full((48, 10), 0.15**0.5))
    assert model.layer_sizes == (480, 512, 256, 128, 120)
    assert model(torch.zeros(2, 48)).shape == (2, 12)


def test_tanh_option_bounds_actions():
    model = randomised_popsan(4, 3, (16,), 3, "cpu", decoder_tanh=True)
    with torch.no_grad():
        model.decoder_weight.mul_(50)
    out = model(torch.randn(64, 4))
    assert out.abs().max() <= 1.0


@pytest.mark.parametrize("backend", ["warp", "torch"])
def test_bernoulli_mode_is_seed_reproducible(backend):
    def run(seed):
        model = randomised_popsan(6, 2, (16,), 5, "cpu", encoding="bernoulli", backend=backend)
        model.seed = seed
        model(torch.randn(50, 6, generator=torch.Generator().manual_seed(3)))
        return model._last_spikes[0]

    assert torch.equal(run(1), run(1))
    assert not torch.equal(run(1), run(2))


def test_spike_counts_and_rates_are_recorded():
    model = randomised_popsan(6, 2, (16, 8), 4, "cpu")
    obs = torch.randn(10, 6)
    model(obs)
    counts = model.spike_counts()
    assert list(counts) == ["encoder", "hidden0", "hidden1", "output"]
    spikes = _layer_spikes(model)
    for (name, c), s in zip(counts.items(), spikes):
        assert c.item() == s.sum().item()
    rates = model.firing_rates()
    assert rates["hidden1"].item() == pytest.approx(counts["hidden1"].item() / (4 * 10 * 8))
    model.start_spike_accumulation()
    model(obs)
    model(obs[:5])
    acc = model.accumulated_firing_rates()
    total_h0 = counts["hidden0"].item() + model.spike_counts()["hidden0"].item()
    assert acc["hidden0"] == pytest.approx(total_h0 / (15 * 4 * 16))


@pytest.mark.parametrize("backend", ["warp", "torch"])
def test_bad_inputs_raise_clear_errors(backend):
    model = warp_snn.PopSAN(6, 2, hidden_dims=(8,), backend=backend)
    with pytest.raises(ValueError, match=r"shape \(batch, 6\)"):
        model(torch.zeros(3, 5))
    with pytest.raises(ValueError, match=r"shape \(batch, 6\)"):
        model(torch.zeros(6))
    with pytest.raises(ValueError, match="NaN or inf"):
        model(torch.tensor([[0.0, 1.0, float("nan"), 0.0, 0.0, 0.0]]))
    with pytest.raises(ValueError, match="NaN or inf"):
        model(torch.full((2, 6), float("inf")))
    with pytest.raises(TypeError, match="floating-point"):
        model(torch.zeros(3, 6, dtype=torch.int64))
    with pytest.raises(TypeError, match="torch.Tensor"):
        model([[0.0] * 6])
    with pytest.raises(ValueError, match="timesteps"):
        warp_snn.PopSAN(6, 2, timesteps=0)
    with pytest.raises(ValueError, match="timesteps"):
        model.timesteps = -1
    with pytest.raises(ValueError, match="backend"):
        warp_snn.PopSAN(6, 2, backend="cuda-magic")
    with pytest.raises(ValueError, match="encoding"):
        warp_snn.PopSAN(6, 2, encoding="poisson?")
    with pytest.raises(ValueError, match="hidden_dims"):
        warp_snn.PopSAN(6, 2, hidden_dims=(0,))


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_mismatched_devices_raise():
    model = warp_snn.PopSAN(6, 2, hidden_dims=(8,), device="cuda:0")
    with pytest.raises(ValueError, match="are on cpu but the parameters are on cuda"):
        model(torch.zeros(3, 6))


def test_mismatched_devices_raise_on_meta_tensor():
    model = warp_snn.PopSAN(6, 2, hidden_dims=(8,))
    with pytest.raises(ValueError, match="observations are on meta"):
        model(torch.zeros(3, 6, device="meta"))


def test_inference_export_matches_module_and_scripts():
    from warp_snn.export import PopSANInference

    model = randomised_popsan(7, 3, (24, 12), 5, "cpu")
    obs = torch.randn(64, 7) * 2
    with torch.no_grad():
        expected = model(obs)
        exported = PopSANInference(model)
        torch.testing.assert_close(exported(obs), expected, rtol=0, atol=1e-6)
        scripted = torch.jit.script(exported)
        torch.testing.assert_close(scripted(obs), expected, rtol=0, atol=1e-6)


def test_rsl_rl_actor_model_samples_and_exports():
    from tensordict import TensorDict

    from warp_snn.rsl_rl_actor import PopSANActorModel

    obs = TensorDict({"policy": torch.randn(16, 9)}, batch_size=[16])
    actor = PopSANActorModel(obs, {"actor": ["policy"]}, "actor", 4, hidden_dims=(16, 8), timesteps=3,
                             distribution_cfg={"class_name": "GaussianDistribution", "init_std": 1.0})
    mean = actor(obs)
    sample = actor(obs, stochastic_output=True)
    assert mean.shape == sample.shape == (16, 4)
    assert not torch.equal(mean, sample)
    log_prob = actor.get_output_log_prob(sample)
    assert log_prob.shape == (16,)
    log_prob.sum().backward()
    assert actor.popsan.encoder_mean.grad is not None
    jit = torch.jit.script(actor.as_jit())
    torch.testing.assert_close(jit(obs["policy"]), mean.detach(), rtol=0, atol=1e-6)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_graph_inference_matches_eager_and_follows_parameter_updates():
    model = randomised_popsan(9, 4, (32, 16), 5, "cuda:0")
    obs = torch.randn(257, 9, device="cuda:0") * 2
    with torch.no_grad():
        eager = model(obs)
        eager_spikes = [s.clone() for s in model._last_spikes]
        model.graph_inference = True
        graphed = model(obs)
        assert torch.equal(graphed, eager)
        for a, b in zip(model._last_spikes, eager_spikes):
            assert torch.equal(a, b)
        graphed_again = model(obs * 0.5)  # a replay with new inputs
        model.graph_inference = False
        assert torch.equal(graphed_again, model(obs * 0.5))
        model.synapses[0].weight.mul_(1.5)  # in-place update, as an optimizer step does
        model.graph_inference = True
        updated = model(obs)
        model.graph_inference = False
        assert torch.equal(updated, model(obs))
    out = model(obs.requires_grad_(True))  # with autograd on, the eager path runs
    assert out.grad_fn is not None


def _per_layer_ops_forward(model, obs, seed):
    """The network through warp_snn.functional's per-layer ops (the composition `popsan_network` fuses)."""
    from warp_snn.synapse import spike_linear

    t_steps, batch = model.timesteps, obs.shape[0]
    x, _ = warp_snn.pop_encode(obs, model.encoder_mean, model.encoder_std, t_steps,
                               model.encoder_params.threshold, seed)
    for synapse in model.synapses:
        current = spike_linear(x.reshape(t_steps * batch, -1), synapse.weight, synapse.bias, False)
        x = warp_snn.lif_multistep(current.view(t_steps, batch, -1), model.lif)
    rates = x.mean(dim=0).view(batch, model.act_dim, model.pop_dim)
    action = (rates * model.decoder_weight).sum(dim=-1) + model.decoder_bias
    return torch.tanh(action) if model.decoder_tanh else action


@pytest.mark.parametrize("device", devices())
@pytest.mark.parametrize("encoding,tanh", [("bernoulli", False), ("deterministic", True)])
def test_network_function_matches_per_layer_ops(device, encoding, tanh):
    """Bernoulli encoding (carry 0 in the encoder backward) and the tanh decoder through the fused
    network, against the separately tested per-layer ops with the same encoder seed."""
    model = randomised_popsan(6, 3, (24, 16), 4, device, seed=3, encoding=encoding, decoder_tanh=tanh)
    model.tf32_split = False
    obs = (torch.randn(33, 6, device=device) * 2).requires_grad_(True)
    weights = torch.linspace(-1, 1, 3, device=device)
    action = model(obs)
    seed = model._calls and ((model.seed * 1_000_003 + model._calls) & 0x7FFFFFFF)
    grads = torch.autograd.grad((action * weights).sum(), [obs, *model.parameters()])
    reference = _per_layer_ops_forward(model, obs, seed if encoding == "bernoulli" else None)
    grads_ref = torch.autograd.grad((reference * weights).sum(), [obs, *model.parameters()])
    torch.testing.assert_close(action, reference, rtol=0, atol=1e-5)
    for name, g, g_ref in zip(["obs", *(n for n, _ in model.named_parameters())], grads, grads_ref):
        assert_grads_close(g, g_ref, name)


def test_stacked_split_is_exact_and_follows_in_place_updates():
    from warp_snn.synapse import StackedSplit

    weight = torch.randn(7, 5)
    cache = StackedSplit()
    stacked = cache(weight)
    hi, lo = stacked[:7], stacked[7:]
    assert torch.equal(hi + lo, weight)
    assert not (hi.view(torch.int32) & 0x1FFF).any()  # TF32 keeps 10 mantissa bits
    assert cache(weight) is stacked  # unchanged weight: cached
    with torch.no_grad():
        weight.mul_(3.0)  # an optimizer step is in place: the version changes
    assert torch.equal(cache(weight)[:7] + cache(weight)[7:], weight)
    with torch.no_grad():
        weight.add_(1.0)
    with torch.inference_mode():  # a rollout refreshes the cache; the update then saves it for backward
        refreshed = cache(weight)
    assert not refreshed.is_inference()


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_training_after_an_inference_mode_rollout():
    model = randomised_popsan(9, 4, (32, 16), 5, "cuda:0")
    obs = torch.randn(64, 9, device="cuda:0")
    with torch.inference_mode():
        rollout_obs = obs * 1.0
        model(rollout_obs)
    model(rollout_obs.clone()).sum().backward()  # rsl-rl's update reads observations stored in the rollout
    assert all(p.grad is not None for p in model.parameters())


def test_backward_gets_no_zero_gradients_for_the_spike_outputs():
    """The layer spikes are outputs of the network Function without gradients; autograd must not fill a
    (T, B, N) zero tensor per layer for them (gigabytes per PPO minibatch on rough terrain)."""
    from torch.profiler import profile

    model = randomised_popsan(9, 4, (32, 16), 5, "cpu")
    obs = torch.randn(33, 9)
    model(obs).sum().backward()
    with profile() as prof:
        model(obs).sum().backward()
    names = [e.name for e in prof.events()]
    assert "_PopSANNetworkBackward" in names
    assert "aten::zeros" not in names and "aten::zero_" not in names


@pytest.mark.parametrize("hidden", [(32, 16), ()])
def test_readout_only_backward_skips_the_spiking_layers(hidden, monkeypatch):
    """With only the decoder trainable (`policy.frozen=[encoder,synapses]`) the backward is the readout's
    alone: the same decoder gradients as the full backward's, no kernel launched, no voltages kept."""
    import warp_snn.network as network

    model = randomised_popsan(9, 4, hidden, 5, "cpu", seed=3)
    model.backend = "warp"
    obs = torch.randn(65, 9)
    weights = torch.linspace(-1, 1, 4)
    decoder = [model.decoder_weight, model.decoder_bias]
    full = torch.autograd.grad((model(obs) * weights).sum(), decoder)
    for name, param in model.named_parameters():
        param.requires_grad_(name.startswith("decoder_"))
    launched, stored = [], []
    real_launch, real_forward = network.launch, network.network_forward
    monkeypatch.setattr(network, "launch",
                        lambda kernel, *a, **k: (launched.append(kernel), real_launch(kernel, *a, **k)))
    monkeypatch.setattr(network, "network_forward",
                        lambda *a, store: (stored.append(store), real_forward(*a, store=store))[1])
    action = model(obs)
    forward_launches = len(launched)
    readout = torch.autograd.grad((action * weights).sum(), decoder)
    assert stored == [False] and forward_launches > 0 and len(launched) == forward_launches
    for g, g_full, name in zip(readout, full, ("decoder_weight", "decoder_bias")):
        torch.testing.assert_close(g, g_full, rtol=1e-6, atol=1e-7, msg=name)
    # and a trainable synapse brings the whole backward back
    model.synapses[0].weight.requires_grad_(True)
    torch.autograd.grad((model(obs) * weights).sum(), model.synapses[0].weight)
    assert stored[-1] is True and len(launched) > 2 * forward_launches


@pytest.mark.parametrize("device", devices())
def test_backward_tf32_keeps_the_forward_and_bounds_the_gradient_error(device):
    """`backward_tf32` changes only the backward's products: the same actions; gradients identical on the CPU
    (no TF32 there), within TF32's rounding of the exact split ones on CUDA (a PPO-minibatch-sized call, where
    the backward takes the split)."""
    batch = 16384 if device.startswith("cuda") else 64  # 5 x 16384 rows: above the split's threshold
    model = randomised_popsan(48, 12, (64, 32), 5, device, seed=4)
    obs = torch.randn(batch, 48, device=device)
    weights = torch.linspace(-1, 1, 12, device=device)
    results = []
    for tf32 in (False, True):
        model.backward_tf32 = tf32
        action = model(obs)
        grads = torch.autograd.grad((action * weights).sum(), list(model.parameters()))
        results.append((action.detach(), grads))
    (exact_action, exact), (action, grads) = results
    assert torch.equal(action, exact_action)
    names = [name for name, _ in model.named_parameters()]
    for name, g, g_exact in zip(names, grads, exact, strict=True):
        if device.startswith("cuda"):
            assert_grads_close(g, g_exact, name, rtol=2e-2)
        else:
            assert torch.equal(g, g_exact), name


def test_backward_tf32_reaches_the_actor_from_the_training_config():
    from tasks.cli import parse_train_args
    from tasks.trainer import rsl_rl_config

    train, _ = parse_train_args(["task=a1_flat", "device=cpu", "policy.backward_tf32=true"])
    assert rsl_rl_config(train)["actor"]["backward_tf32"] is True
    train, _ = parse_train_args(["task=a1_flat", "device=cpu", "stages=2", "policy.backward_tf32=true"])
    assert "backward_tf32" not in rsl_rl_config(train)["actor"]  # the multi-stage actor keeps the exact split


def test_surrogate_half_width_reaches_the_actors_and_only_the_gradient():
    from tensordict import TensorDict

    from tasks.cli import parse_train_args
    from tasks.trainer import rsl_rl_config
    from warp_snn.rsl_rl_actor import PopSANActorModel
    from warp_snn.rsl_rl_multistage import MultiStagePopSANActorModel

    for extra in ([], ["stages=2"]):
        train, _ = parse_train_args(["task=a1_flat", "device=cpu", "policy.surrogate_half_width=1.0", *extra])
        assert rsl_rl_config(train)["actor"]["surrogate_half_width"] == 1.0
    obs = TensorDict({"policy": torch.randn(32, 9)}, batch_size=[32])
    results = []
    for width in (0.5, 1.5):
        torch.manual_seed(0)
        actor = PopSANActorModel(obs, {"actor": ["policy"]}, "actor", 4, hidden_dims=(16, 8), timesteps=3,
                                 surrogate_half_width=width)
        assert actor.popsan.lif.surrogate_half_width == width
        mean = actor(obs)
        mean.square().sum().backward()
        results.append((mean.detach(), actor.popsan.synapses[0].weight.grad.clone()))
    (mean_a, grad_a), (mean_b, grad_b) = results
    assert torch.equal(mean_a, mean_b)  # same weights, same spikes
    assert not torch.allclose(grad_a, grad_b)  # the wider window passes gradient through more neurons
    torch.manual_seed(0)
    multi = MultiStagePopSANActorModel(obs, {"actor": ["policy"]}, "actor", 4, hidden_dims=(8, 8),
                                       stage_timesteps=(2, 1), surrogate_half_width=0.8)
    assert multi.popsan.lif.surrogate_half_width == 0.8
