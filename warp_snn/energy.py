"""Energy estimate of a spiking actor by the paper's convention (45 nm CMOS, 32-bit float).

- The population encoder is the one layer with real-valued arithmetic: each of its
  obs_dim * pop_dim Gaussian receptive fields counts as one MAC (E_MAC = 4.6 pJ) per inference.
- Every later synaptic layer l is counted as accumulates (E_AC = 0.9 pJ):
  SOP_l = r_{l-1} * T * fan_in_l * fan_out_l, with r_{l-1} the measured firing rate of its input
  spikes (spikes per neuron per timestep).
- The ANN baseline of the same hidden sizes (obs -> hidden -> act) is counted all-MAC.
- Not counted (as in the paper): neuron state updates, the rate decoder, memory traffic.
"""

from __future__ import annotations

from dataclasses import dataclass, field

E_MAC_PJ = 4.6
E_AC_PJ = 0.9


@dataclass(frozen=True)
class EnergyRow:
    name: str
    kind: str  # "MAC" or "AC"
    input_rate: float | None
    ops: float
    energy_pj: float


@dataclass
class EnergyTable:
    snn: list[EnergyRow] = field(default_factory=list)
    ann: list[EnergyRow] = field(default_factory=list)
    timesteps: int = 1

    @property
    def snn_total_pj(self) -> float:
        return sum(r.energy_pj for r in self.snn)

    @property
    def ann_total_pj(self) -> float:
        return sum(r.energy_pj for r in self.ann)

    @property
    def saving_percent(self) -> float:
        return 100.0 * (1.0 - self.snn_total_pj / self.ann_total_pj)

    def format(self) -> str:
        lines = [f"{'layer':<22}{'kind':<6}{'in rate':>9}{'ops':>14}{'energy [pJ]':>14}"]
        for title, rows in (("SNN, T=%d" % self.timesteps, self.snn), ("ANN", self.ann)):
            lines.append(f"-- {title}")
            for r in rows:
                rate = "" if r.input_rate is None else f"{r.input_rate:.4f}"
                lines.append(f"{r.name:<22}{r.kind:<6}{rate:>9}{r.ops:>14.1f}{r.energy_pj:>14.1f}")
        lines.append(f"SNN total {self.snn_total_pj:.1f} pJ = {self.snn_total_pj / 1e3:.3f} x1e-6 mJ")
        lines.append(f"ANN total {self.ann_total_pj:.1f} pJ = {self.ann_total_pj / 1e3:.3f} x1e-6 mJ")
        lines.append(f"saving {self.saving_percent:.2f} %")
        return "\n".join(lines)


def ann_rows(obs_dim: int, hidden_dims, act_dim: int, e_mac: float = E_MAC_PJ) -> list[EnergyRow]:
    """All-MAC rows of the ANN obs -> hidden -> act (the paper's baseline)."""
    sizes = (obs_dim, *hidden_dims, act_dim)
    return [EnergyRow(f"fc{i}", "MAC", None, float(a * b), a * b * e_mac)
            for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:]))]


def energy_table(model, firing_rates: dict[str, float] | None = None, e_mac: float = E_MAC_PJ,
                 e_ac: float = E_AC_PJ) -> EnergyTable:
    """Per-layer operations and energy of `model` (a PopSAN) and of its ANN counterpart.

    `firing_rates` maps the model's layer names (encoder, hidden0, ..., output) to measured
    spike rates; by default the rates accumulated since `start_spike_accumulation()` are used,
    else those of the last forward.
    """
    if firing_rates is None:
        try:
            firing_rates = model.accumulated_firing_rates()
        except RuntimeError:
            firing_rates = {k: float(v) for k, v in model.firing_rates().items()}
    missing = [n for n in model.layer_names[:-1] if n not in firing_rates]
    if missing:
        raise ValueError(f"energy_table: firing_rates lacks layers {missing}")
    T = model.timesteps
    table = EnergyTable(timesteps=T)
    n_enc = model.obs_dim * model.pop_dim
    table.snn.append(EnergyRow("encoder (gaussian)", "MAC", None, float(n_enc), n_enc * e_mac))
    sizes = model.layer_sizes
    for index in range(len(sizes) - 1):
        src = model.layer_names[index]
        rate = float(firing_rates[src])
        sop = rate * T * sizes[index] * sizes[index + 1]
        table.snn.append(EnergyRow(f"{src}->{model.layer_names[index + 1]}", "AC", rate, sop, sop * e_ac))
    table.ann = ann_rows(model.obs_dim, model.hidden_dims, model.act_dim, e_mac)
    return table
