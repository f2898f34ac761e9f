"""NIR export of PopSAN: write, read back, and re-run the reloaded graph against the module."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from snn_helpers import randomised_popsan

nir = pytest.importorskip("nir")

import warp_snn  # noqa: E402
from warp_snn import LIFParams  # noqa: E402
from warp_snn.nir_export import nir_action, nir_encoder_spikes, simulate_nir, to_nir  # noqa: E402


@pytest.mark.parametrize("hidden,timesteps", [((24, 16), 5), ((20,), 3)])
def test_reloaded_graph_reproduces_every_layer(tmp_path, hidden, timesteps):
    model = randomised_popsan(6, 3, hidden, timesteps, "cpu", seed=len(hidden))
    obs = torch.randn(40, 6) * 2
    with torch.no_grad():
        action = model(obs)
    spikes = [s.numpy() for s in model._last_spikes]

    path = tmp_path / "popsan.nir"
    warp_snn.to_nir(model, path)
    graph = nir.read(str(path))

    lif = [n for n, node in graph.nodes.items() if isinstance(node, nir.CubaLIF)]
    assert lif == [f"lif_{name}" for name in model.layer_names[1:]]
    node = graph.nodes["lif_hidden0"]
    np.testing.assert_allclose(node.tau_syn, 2.0)
    np.testing.assert_allclose(node.tau_mem, 4.0)
    np.testing.assert_allclose(node.w_in, 2.0)
    np.testing.assert_allclose(node.r, 4.0)
    np.testing.assert_allclose(node.v_threshold, 0.5)
    np.testing.assert_allclose(node.v_reset, 0.0)
    assert int(graph.metadata["timesteps"]) == timesteps

    encoded = nir_encoder_spikes(graph, obs.numpy())
    np.testing.assert_array_equal(encoded, spikes[0])
    outputs = simulate_nir(graph, spikes[0])
    for name, s in zip(model.layer_names[1:], spikes[1:]):
        np.testing.assert_array_equal(outputs[f"lif_{name}"], s, err_msg=f"spikes of {name}")
        assert 0.02 < s.mean() < 0.98, name
    np.testing.assert_allclose(nir_action(graph, outputs), action.numpy(), rtol=0, atol=1e-5)


def test_hand_computed_train_through_nir():
    # one neuron, W = 1, b = 0, constant input 0.2: the hand-computed train of test_snn_kernels
    graph = nir.NIRGraph(
        nodes={"input": nir.Input(input_type=np.array([1])),
               "fc": nir.Affine(weight=np.ones((1, 1), np.float32), bias=np.zeros(1, np.float32)),
               "lif": nir.CubaLIF(tau_syn=np.array([2.0]), tau_mem=np.array([4.0]), r=np.array([4.0]),
                                  v_leak=np.array([0.0]), v_threshold=np.array([0.5]), w_in=np.array([2.0])),
               "output": nir.Output(output_type=np.array([1]))},
        edges=[("input", "fc"), ("fc", "lif"), ("lif", "output")])
    out = simulate_nir(graph, np.full((5, 1, 1), 0.2, np.float32))
    assert out["lif"].flatten().tolist() == [0.0, 0.0, 1.0, 0.0, 1.0]


def test_custom_decays_map_to_their_time_constants(tmp_path):
    lif = LIFParams(current_decay=0.3, voltage_decay=0.9, threshold=0.8)
    model = randomised_popsan(4, 2, (16,), 4, "cpu", lif=lif)
    graph = to_nir(model)
    node = graph.nodes["lif_hidden0"]
    np.testing.assert_allclose(node.tau_syn, 1 / 0.7, rtol=1e-6)
    np.testing.assert_allclose(node.tau_mem, 10.0, rtol=1e-5)
    np.testing.assert_allclose(node.v_threshold, 0.8)
    obs = torch.randn(30, 4)
    with torch.no_grad():
        model(obs)
    outputs = simulate_nir(graph, model._last_spikes[0].numpy())
    # 1 - 1/tau is 0.3 only up to rounding here, so compare rates rather than every spike
    for name, s in zip(model.layer_names[1:], model._last_spikes[1:]):
        assert abs(outputs[f"lif_{name}"].mean() - s.numpy().mean()) < 0.01


def test_to_nir_rejects_what_it_cannot_map():
    with pytest.raises(TypeError, match="single-stage PopSAN"):
        to_nir(warp_snn.MultiStagePopSAN(4, 2, hidden_dims=(8, 8), stage_timesteps=(2, 1)))
    model = warp_snn.PopSAN(4, 2, hidden_dims=(8,), lif=LIFParams(current_decay=1.0))
    with pytest.raises(ValueError, match="current_decay"):
        to_nir(model)
