"""Energy accounting on a constructed network with known firing rates."""

from __future__ import annotations

import pytest
import torch

import warp_snn


def test_energy_table_equals_hand_computed_figures():
    model = warp_snn.PopSAN(4, 2, hidden_dims=(10, 6), pop_dim=5, timesteps=3)
    rates = {"encoder": 0.2, "hidden0": 0.5, "hidden1": 0.25, "output": 0.4}
    table = warp_snn.energy_table(model, rates)
    # encoder: 4 * 5 gaussians as MAC
    # enc->h0: 0.2 * 3 * 20 * 10 = 120 SOP; h0->h1: 0.5 * 3 * 10 * 6 = 90; h1->out: 0.25 * 3 * 6 * 10 = 45
    snn = 20 * 4.6 + (120 + 90 + 45) * 0.9
    ann = (4 * 10 + 10 * 6 + 6 * 2) * 4.6
    assert [r.ops for r in table.snn] == pytest.approx([20, 120, 90, 45])
    assert table.snn_total_pj == pytest.approx(snn)
    assert table.ann_total_pj == pytest.approx(ann)
    assert table.saving_percent == pytest.approx(100 * (1 - snn / ann))
    text = table.format()
    assert "saving" in text and "hidden0->hidden1" in text


def test_energy_table_uses_measured_rates():
    torch.manual_seed(0)
    model = warp_snn.PopSAN(4, 2, hidden_dims=(10,), pop_dim=5, timesteps=2)
    model.start_spike_accumulation()
    model(torch.randn(7, 4))
    rates = model.accumulated_firing_rates()
    table = warp_snn.energy_table(model)
    assert table.snn[1].input_rate == pytest.approx(rates["encoder"])
    assert table.snn[1].ops == pytest.approx(rates["encoder"] * 2 * 20 * 10)


def test_energy_table_rejects_missing_layers():
    model = warp_snn.PopSAN(4, 2, hidden_dims=(10,), pop_dim=5)
    with pytest.raises(ValueError, match="hidden0"):
        warp_snn.energy_table(model, {"encoder": 0.1})
