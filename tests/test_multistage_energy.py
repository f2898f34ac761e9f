"""Energy accounting of a MultiStagePopSAN on known rates and on measured ones."""

from __future__ import annotations

import pytest
import torch

import warp_snn
from warp_snn.multistage import MultiStagePopSAN


def test_multistage_energy_equals_hand_computed_figures():
    model = MultiStagePopSAN(4, 2, hidden_dims=(10, 6), stage_timesteps=(3, 2), pop_dim=5)
    assert model.stage_layers == (1, 1)
    rates = {"encoder": 0.2, "hidden0": 0.5, "stage1_input": 0.4, "hidden1": 0.25, "output": 0.1}
    table = warp_snn.multistage_energy_table(model, rates)
    # encoder: 4 * 5 gaussians (MAC); enc->h0 at T1 = 3: 0.2 * 3 * 20 * 10 = 120 SOP
    # shrink 3 -> 2 of the 10 hidden0 outputs: 2 * 3 * 10 = 60 MAC
    # stage1_input->h1 at T2 = 2: 0.4 * 2 * 10 * 6 = 48 SOP; h1->out: 0.25 * 2 * 6 * 10 = 30 SOP
    assert [r.name for r in table.snn] == ["encoder (gaussian)", "encoder->hidden0", "shrink T3->T2",
                                           "stage1_input->hidden1", "hidden1->output"]
    assert [r.kind for r in table.snn] == ["MAC", "AC", "MAC", "AC", "AC"]
    assert [r.ops for r in table.snn] == pytest.approx([20, 120, 60, 48, 30])
    snn = (20 + 60) * 4.6 + (120 + 48 + 30) * 0.9
    ann = (4 * 10 + 10 * 6 + 6 * 2) * 4.6
    assert table.snn_total_pj == pytest.approx(snn)
    assert table.ann_total_pj == pytest.approx(ann)
    assert table.timesteps == 2
    assert "shrink T3->T2" in table.format()


def test_single_stage_table_equals_popsan_table():
    rates = {"encoder": 0.2, "hidden0": 0.5, "hidden1": 0.25, "output": 0.4}
    popsan = warp_snn.energy_table(warp_snn.PopSAN(4, 2, hidden_dims=(10, 6), pop_dim=5, timesteps=3), rates)
    multi = warp_snn.multistage_energy_table(
        MultiStagePopSAN(4, 2, hidden_dims=(10, 6), pop_dim=5, stage_timesteps=(3,)), rates)
    assert [r.ops for r in multi.snn] == pytest.approx([r.ops for r in popsan.snn])
    assert multi.snn_total_pj == pytest.approx(popsan.snn_total_pj)


def test_multistage_energy_uses_measured_rates():
    torch.manual_seed(0)
    model = MultiStagePopSAN(4, 2, hidden_dims=(10, 8, 6), pop_dim=5, stage_timesteps=(3, 2, 1))
    model.start_spike_accumulation()
    model(torch.randn(7, 4))
    rates = model.accumulated_firing_rates()
    table = warp_snn.multistage_energy_table(model)
    row = next(r for r in table.snn if r.name == "stage2_input->hidden2")
    assert row.input_rate == pytest.approx(rates["stage2_input"])
    assert row.ops == pytest.approx(rates["stage2_input"] * 1 * 8 * 6)
    assert not any("aux" in r.name for r in table.snn)
    with pytest.raises(ValueError, match="stage1_input"):
        warp_snn.multistage_energy_table(model, {"encoder": 0.1, "hidden0": 0.1, "hidden1": 0.1, "hidden2": 0.1})
