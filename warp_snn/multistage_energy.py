"""Energy estimate of a MultiStagePopSAN, by the convention of `warp_snn.energy` (45 nm, fp32).

- Encoder: obs_dim * pop_dim Gaussian fields, one MAC (4.6 pJ) each per inference.
- Every synaptic layer l, AC (0.9 pJ): SOP_l = r_in * T_s * fan_in * fan_out, with T_s the T of
  the stage the layer runs in and r_in the measured rate of its input. For the first layer of a
  stage s > 1 the input is the shrunk, real-valued I_s; its "rate" is the mean value of I_s
  (which equals the firing rate for 0/1 inputs). Strictly, real-valued inputs need MACs; by
  linearity, W I_s[u] = sum_t alpha[u, t] (W O_(s-1)[t]), so hardware can run that layer as ACs
  on the binary O_(s-1) and mix the currents afterwards -- the convention counts it as ACs.
- Temporal shrinking between stages s-1 -> s: T_s * T_(s-1) * N MACs per sample (the mixing
  I[u, n] = sum_t alpha[u, t] O[t, n] of the N stage outputs); the population mean and the
  T_s x T_(s-1) softmax are not counted.
- Not counted: auxiliary heads (training only), neuron state updates, the decoder, memory.
- The ANN baseline of the same hidden sizes is counted all-MAC, as for PopSAN.
"""

from __future__ import annotations

from .energy import E_AC_PJ, E_MAC_PJ, EnergyRow, EnergyTable, ann_rows
from .multistage import MultiStagePopSAN


def multistage_energy_table(model: MultiStagePopSAN, firing_rates: dict[str, float] | None = None,
                            e_mac: float = E_MAC_PJ, e_ac: float = E_AC_PJ) -> EnergyTable:
    """Per-layer operations and energy of a multi-stage PopSAN and of its ANN counterpart.

    `firing_rates` maps the layer names (encoder, hidden0, ..., and stage{s}_input for s >= 1) to
    measured rates; by default the accumulated rates, else those of the last forward. The table's
    `timesteps` is the T of the final stage (the paper's table is indexed by it).
    """
    if firing_rates is None:
        try:
            firing_rates = model.accumulated_firing_rates()
        except RuntimeError:
            firing_rates = {k: float(v) for k, v in model.firing_rates().items()}
    needed = [*model.layer_names[:-1], *model.stage_input_names]
    missing = [n for n in needed if n not in firing_rates]
    if missing:
        raise ValueError(f"multistage_energy_table: firing_rates lacks layers {missing}")
    table = EnergyTable(timesteps=model.stage_timesteps[-1])
    n_enc = model.obs_dim * model.pop_dim
    table.snn.append(EnergyRow("encoder (gaussian)", "MAC", None, float(n_enc), n_enc * e_mac))
    sizes, steps = model.layer_sizes, model.stage_timesteps
    stage_starts = {model.first_synapse_of_stage(s): s for s in range(1, model.n_stages)}
    for index in range(len(sizes) - 1):
        stage = model.synapse_stage[index]
        src = model.layer_names[index]
        if index in stage_starts:
            s = stage_starts[index]
            macs = float(steps[s] * steps[s - 1] * sizes[index])
            table.snn.append(EnergyRow(f"shrink T{steps[s - 1]}->T{steps[s]}", "MAC", None, macs, macs * e_mac))
            src = model.stage_input_names[s - 1]
        rate = float(firing_rates[src])
        sop = rate * steps[stage] * sizes[index] * sizes[index + 1]
        name = f"{src}->{model.layer_names[index + 1]}"
        table.snn.append(EnergyRow(name, "AC", rate, sop, sop * e_ac))
    table.ann = ann_rows(model.obs_dim, model.hidden_dims, model.act_dim, e_mac)
    return table
