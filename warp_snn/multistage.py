"""Multi-stage PopSAN with temporal shrinking and auxiliary heads (the paper's Sec. "Temporal Shrinking").

The encoder emits T_1 timesteps. The hidden layers are split into stages; stage i runs its layers
at T_i, and between stages `warp_snn.shrinking` maps the T_i output spikes of stage i to the
T_(i+1) real-valued inputs of stage i+1. The output population belongs to the last stage. After
every stage but the last, an auxiliary head (one LIF layer of act_dim * pop_dim neurons at T_i and
its own rate decoder) gives an extra action mean for the auxiliary losses; heads are training-only.

The layer code is the one of `PopSAN`: `pop_encode`, `spike_linear`, `lif_multistep` for
`backend="warp"`, and the per-timestep `warp_snn.reference` loop for `backend="torch"`; the
parameter names of the encoder, main synapses and decoder are those of `PopSAN`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import nn

from . import functional as F
from .params import EncoderParams, LIFParams
from .population import PopulationActorBase
from .reference import pop_encode_reference, spiking_mlp_reference
from .shrinking import temporal_shrink, temporal_shrink_reference
from .synapse import spike_linear



def default_stage_layers(n_hidden: int, n_stages: int) -> tuple[int, ...]:
    """Hidden layers per stage, as even as possible, earlier stages taking the remainder."""
    base, extra = divmod(n_hidden, n_stages)
    return tuple(base + (1 if i < extra else 0) for i in range(n_stages))


def decode_rates(spikes: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor, tanh: bool) -> torch.Tensor:
    """Rate decoder: spikes (T, B, A * P) -> mean rate per neuron -> per-action linear readout (B, A)."""
    act_dim, pop_dim = weight.shape
    rates = spikes.mean(dim=0).view(spikes.shape[1], act_dim, pop_dim)
    action = (rates * weight).sum(dim=-1) + bias
    return torch.tanh(action) if tanh else action


class MultiStagePopSAN(PopulationActorBase):
    """Spiking actor in stages of shrinking T: observation (B, obs_dim) -> action mean (B, act_dim).

    Parameters: those of `PopSAN` (`encoder_mean`, `encoder_std`, `synapses`, `decoder_weight`,
    `decoder_bias`), plus `shrink_weights[i]` (T_(i+2), T_(i+1)) between stages and, with
    `aux_heads=True`, `aux_synapses[i]`, `aux_decoder_weights[i]`, `aux_decoder_biases[i]` for the
    heads after stages 1..n-1.

    `forward(obs)` returns the final action mean. It also runs the auxiliary heads when the module
    is in training mode and autograd is recording (a PPO update, not a rollout under no_grad); the
    means of the last forward are in `head_means` ([aux_1, ..., aux_(n-1), final], or [final] when
    the heads were skipped). `forward_all(obs)` always runs the heads and returns that list.
    """

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        hidden_dims: Sequence[int] = (512, 256, 128),
        stage_timesteps: Sequence[int] = (3, 2, 1),
        stage_layers: Sequence[int] | None = None,
        pop_dim: int = 10,
        aux_heads: bool = True,
        mean_range: tuple[float, float] = (-5.0, 5.0),
        std_init: float = math.sqrt(0.15),
        encoding: str = "deterministic",
        lif: LIFParams = LIFParams(),
        encoder: EncoderParams = EncoderParams(),
        decoder_tanh: bool = False,
        backend: str = "warp",
        check_inputs: bool = True,
        tf32_split: bool | str = "auto",
        seed: int = 0,
        device: torch.device | str | None = None,
    ):
        super().__init__()
        name = type(self).__name__
        hidden_dims = tuple(hidden_dims)
        if not hidden_dims or any((not isinstance(h, int)) or h < 1 for h in hidden_dims):
            raise ValueError(f"{name}: hidden_dims must be a non-empty tuple of positive ints, got {hidden_dims}")
        stage_timesteps = tuple(stage_timesteps)
        if not stage_timesteps or any((not isinstance(t, int)) or t < 1 for t in stage_timesteps):
            raise ValueError(f"{name}: stage_timesteps must be ints >= 1, got {stage_timesteps}")
        n_stages = len(stage_timesteps)
        if n_stages > len(hidden_dims) + 1:
            raise ValueError(f"{name}: {n_stages} stages need at least {n_stages - 1} hidden layers")
        if stage_layers is None:
            # the last stage always holds the output population, so it may hold no hidden layer
            stage_layers = (default_stage_layers(len(hidden_dims), n_stages) if n_stages <= len(hidden_dims)
                            else (1,) * (n_stages - 1) + (0,))
        stage_layers = tuple(stage_layers)
        if (len(stage_layers) != n_stages or sum(stage_layers) != len(hidden_dims)
                or any(k < 1 for k in stage_layers[:-1]) or stage_layers[-1] < 0):
            raise ValueError(
                f"{name}: stage_layers must give each of the {n_stages} stages >= 1 hidden layers (the last >= 0) "
                f"summing to {len(hidden_dims)}, got {stage_layers}")

        self.stage_timesteps = stage_timesteps
        self.stage_layers = stage_layers
        self._setup_population(obs_dim, act_dim, hidden_dims, pop_dim, mean_range, std_init, encoding, lif,
                               encoder, decoder_tanh, backend, check_inputs, tf32_split, seed)
        sizes = self.layer_sizes
        bound = self.decoder_init_bound
        # W = 0: alpha starts exactly uniform, every next-stage step sees the stage's mean rate
        self.shrink_weights = nn.ParameterList(
            nn.Parameter(torch.zeros(t_next, t)) for t, t_next in zip(stage_timesteps[:-1], stage_timesteps[1:]))

        # synapse l feeds spiking layer l + 1 (hidden l, or the output population); stage of each
        self.synapse_stage = tuple(s for s, k in enumerate(stage_layers) for _ in range(k)) + (n_stages - 1,)
        self.stage_output_sizes = tuple(sizes[sum(stage_layers[: s + 1])] for s in range(n_stages - 1))
        self.has_aux_heads = bool(aux_heads) and n_stages > 1
        n_aux = n_stages - 1 if self.has_aux_heads else 0
        head_size = act_dim * pop_dim
        self.aux_synapses = nn.ModuleList(nn.Linear(self.stage_output_sizes[s], head_size) for s in range(n_aux))
        self.aux_decoder_weights = nn.ParameterList(
            nn.Parameter(torch.empty(act_dim, pop_dim).uniform_(-bound, bound)) for _ in range(n_aux))
        self.aux_decoder_biases = nn.ParameterList(
            nn.Parameter(torch.empty(act_dim).uniform_(-bound, bound)) for _ in range(n_aux))

        self.layer_names = ("encoder", *(f"hidden{i}" for i in range(len(hidden_dims))), "output")
        self.stage_input_names = tuple(f"stage{s}_input" for s in range(1, n_stages))
        self.head_means: list[torch.Tensor] = []
        self._last_layers: list[torch.Tensor] = []
        self._last_stage_inputs: list[torch.Tensor] = []
        self._accumulated: dict[str, torch.Tensor] | None = None
        self._accumulated_samples = 0
        if device is not None:
            self.to(device)

    # ----------------------------------------------------------------------------------------
    @property
    def n_stages(self) -> int:
        return len(self.stage_timesteps)

    @property
    def timesteps(self) -> int:
        """T_1, the number of encoder timesteps."""
        return self.stage_timesteps[0]

    @property
    def layer_sizes(self) -> tuple[int, ...]:
        """Neurons per spiking layer: encoder population, hidden layers, output population."""
        return (self.obs_dim * self.pop_dim, *self.hidden_dims, self.act_dim * self.pop_dim)

    @property
    def layer_timesteps(self) -> dict[str, int]:
        """T of the stage each spiking layer (and each real-valued stage input) runs at."""
        out = {"encoder": self.stage_timesteps[0]}
        out.update({name: self.stage_timesteps[s] for name, s in zip(self.layer_names[1:], self.synapse_stage)})
        out.update({name: self.stage_timesteps[s] for s, name in enumerate(self.stage_input_names, start=1)})
        return out

    def first_synapse_of_stage(self, stage: int) -> int:
        return sum(self.stage_layers[:stage])

    # ----------------------------------------------------------------------------------------
    def _encode(self, obs: torch.Tensor) -> torch.Tensor:
        t1 = self.stage_timesteps[0]
        threshold = self.encoder_params.threshold
        if self.backend == "warp":
            seed = self._bernoulli_seed() if self.encoding == "bernoulli" else None
            return F.pop_encode(obs, self.encoder_mean, self.encoder_std, t1, threshold, seed)[0]
        generator = self._torch_generator() if self.encoding == "bernoulli" else None
        return pop_encode_reference(obs, self.encoder_mean, self.encoder_std, t1, threshold, generator)

    def _spiking_layers(self, x: torch.Tensor, synapses: Sequence[nn.Linear], binary_input: bool) -> list[torch.Tensor]:
        """Run LIF layers at the T of `x` (T, B, N); returns the (T, B, N_l) spikes of each layer."""
        if self.backend == "torch":
            return [torch.stack(s) for s in spiking_mlp_reference(x, synapses, self.lif)]
        timesteps, batch = x.shape[0], x.shape[1]
        out = []
        for synapse in synapses:
            # the TF32 split is exact only for 0/1 inputs; a shrunk (real-valued) input uses plain fp32
            current = spike_linear(x.reshape(timesteps * batch, -1), synapse.weight, synapse.bias,
                                   self.tf32_split if binary_input else False)
            x = F.lif_multistep(current.view(timesteps, batch, -1), self.lif)
            out.append(x)
            binary_input = True
        return out

    def _shrink(self, spikes: torch.Tensor, stage: int) -> torch.Tensor:
        weight = self.shrink_weights[stage - 1]
        return temporal_shrink(spikes, weight) if self.backend == "warp" else temporal_shrink_reference(spikes, weight)

    def _run(self, obs: torch.Tensor, with_aux: bool) -> list[torch.Tensor]:
        obs = self._validate(obs)
        x = self._encode(obs)
        layers, stage_inputs, means = [x], [], []
        for stage, n_layers in enumerate(self.stage_layers):
            first = self.first_synapse_of_stage(stage)
            last = first + n_layers + (1 if stage == self.n_stages - 1 else 0)
            if stage > 0:
                x = self._shrink(x, stage)
                stage_inputs.append(x)
            stage_out = self._spiking_layers(x, self.synapses[first:last], binary_input=stage == 0)
            layers.extend(stage_out)
            x = stage_out[-1]
            if with_aux and stage < self.n_stages - 1:
                head = self._spiking_layers(x, [self.aux_synapses[stage]], binary_input=True)[-1]
                means.append(decode_rates(head, self.aux_decoder_weights[stage], self.aux_decoder_biases[stage],
                                          self.decoder_tanh))
        means.append(decode_rates(x, self.decoder_weight, self.decoder_bias, self.decoder_tanh))
        self._record(layers, stage_inputs)
        self.head_means = means
        return means

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        with_aux = self.has_aux_heads and self.training and torch.is_grad_enabled()
        return self._run(obs, with_aux)[-1]

    def forward_all(self, obs: torch.Tensor) -> list[torch.Tensor]:
        """Action means of every head, [aux_1, ..., aux_(n-1), final] (only [final] without heads)."""
        return self._run(obs, self.has_aux_heads)

    # ----------------------------------------------------------------------------------------
    def _counts(self, layers, stage_inputs) -> dict[str, torch.Tensor]:
        out = {n: l.detach().sum() for n, l in zip(self.layer_names, layers)}
        out.update({n: x.detach().sum() for n, x in zip(self.stage_input_names, stage_inputs)})
        return out

    def _record(self, layers, stage_inputs) -> None:
        self._last_layers, self._last_stage_inputs = layers, stage_inputs
        if self._accumulated is not None:
            counts = self._counts(layers, stage_inputs)
            self._accumulated = {k: self._accumulated[k] + counts[k] for k in counts}
            self._accumulated_samples += int(layers[0].shape[1])

    def _sizes(self) -> dict[str, int]:
        out = dict(zip(self.layer_names, self.layer_sizes))
        out.update({n: self.stage_output_sizes[s] for s, n in enumerate(self.stage_input_names)})
        return out

    def spike_counts(self) -> dict[str, torch.Tensor]:
        """Total spikes of each spiking layer, and the summed value of each real-valued stage input."""
        if not self._last_layers:
            raise RuntimeError(f"{type(self).__name__}.spike_counts: no forward has run yet")
        return self._counts(self._last_layers, self._last_stage_inputs)

    def firing_rates(self) -> dict[str, torch.Tensor]:
        """Per neuron per timestep (at the layer's own T) of the last forward: spike rates, and for a
        stage input the mean value of the shrunk input (its "rate" in the energy convention)."""
        counts = self.spike_counts()
        batch = int(self._last_layers[0].shape[1])
        steps, sizes = self.layer_timesteps, self._sizes()
        return {k: c / (steps[k] * batch * sizes[k]) for k, c in counts.items()}

    def start_spike_accumulation(self) -> None:
        """Sum spike counts over every following forward (for energy estimates over a rollout)."""
        device = self.encoder_mean.device
        self._accumulated = {k: torch.zeros((), device=device) for k in (*self.layer_names, *self.stage_input_names)}
        self._accumulated_samples = 0

    def accumulated_firing_rates(self) -> dict[str, float]:
        if self._accumulated is None or self._accumulated_samples == 0:
            raise RuntimeError(f"{type(self).__name__}: call start_spike_accumulation() and run a forward first")
        steps, sizes = self.layer_timesteps, self._sizes()
        return {k: float(c) / (self._accumulated_samples * steps[k] * sizes[k]) for k, c in self._accumulated.items()}

    def extra_repr(self) -> str:
        return (f"obs_dim={self.obs_dim}, act_dim={self.act_dim}, hidden_dims={self.hidden_dims}, "
                f"stage_timesteps={self.stage_timesteps}, stage_layers={self.stage_layers}, pop_dim={self.pop_dim}, "
                f"aux_heads={self.has_aux_heads}, encoding={self.encoding!r}, backend={self.backend!r}")
