"""PopSAN: the population-coded spiking actor (Gaussian encoder, current-based LIF MLP, rate decoder).

`backend="warp"` runs the fused Warp kernels (all T timesteps per launch, synaptic products of all
T x B rows in one matrix product); `backend="torch"` runs the plain per-timestep reference loop.
Both use the same parameters and `state_dict`, and compute the same function.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import torch
import torch.nn.functional as F

from .params import EncoderParams, LIFParams
from .population import BACKENDS, ENCODINGS, PopulationActorBase  # noqa: F401 - re-exported
from .graph_training import TrainingGraphs
from .network import NetworkSpec, popsan_network
from .reference import pop_encode_reference, spiking_mlp_reference
from .synapse import StackedSplit, split_tf32, tf32_weight, use_tf32_split


def _linear_tf32(synapse: torch.nn.Linear, x: torch.Tensor) -> torch.Tensor:
    """The synapse with its weight rounded to TF32 (straight-through): the reference of `weight_tf32`."""
    return F.linear(x, tf32_weight(synapse.weight), synapse.bias)


class PopSAN(PopulationActorBase):
    """Spiking actor: observation (B, obs_dim) -> action mean (B, act_dim).

    Parameters: `encoder_mean`, `encoder_std` (obs_dim, pop_dim), `synapses` (one nn.Linear per
    hidden layer plus the output population of act_dim * pop_dim neurons), `decoder_weight`
    (act_dim, pop_dim), `decoder_bias` (act_dim). After each forward, `spike_counts()` and
    `firing_rates()` report the spikes of every layer (encoder, hidden..., output).

    CUDA graphs (warp backend, deterministic encoding): `graph_inference=True` replays inference forwards
    (no autograd) from a graph per batch size; `graph_training=True` replays the forward and backward of
    training calls (`warp_snn.graph_training`). Both read the parameters in place.

    `weight_tf32=True` makes the synapses compute with their weights rounded to TF32 (10 mantissa bits) on
    every device and backend, so that on CUDA each layer's product is one exact TF32 tensor-core product instead
    of the fp32-accurate split's two; the optimizer keeps and steps the fp32 weights (straight-through), and
    exports carry the rounded ones.
    """

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        hidden_dims: Sequence[int] = (512, 256, 128),
        pop_dim: int = 10,
        timesteps: int = 5,
        mean_range: tuple[float, float] = (-5.0, 5.0),
        std_init: float = math.sqrt(0.15),
        encoding: str = "deterministic",
        lif: LIFParams = LIFParams(),
        encoder: EncoderParams = EncoderParams(),
        decoder_tanh: bool = False,
        backend: str = "warp",
        check_inputs: bool = True,
        tf32_split: bool | str = "auto",
        graph_inference: bool = False,
        graph_training: bool = False,
        backward_tf32: bool = False,
        weight_tf32: bool = False,
        seed: int = 0,
        device: torch.device | str | None = None,
    ):
        super().__init__()
        self.graph_inference = graph_inference
        self.graph_training = graph_training
        self.backward_tf32 = backward_tf32  # the warp backend's backward products in TF32 on CUDA (warp_snn.synapse)
        # the synapses compute with their weights rounded to TF32 on every device and backend (the optimizer keeps
        # the fp32 ones; straight-through gradients): one tensor-core product per layer instead of the split's two
        self.weight_tf32 = bool(weight_tf32)
        self._graphs: dict = {}
        self._training_graphs = TrainingGraphs()
        self._splits: list[StackedSplit] = []
        self.timesteps = timesteps
        self._setup_population(obs_dim, act_dim, hidden_dims, pop_dim, mean_range, std_init, encoding, lif,
                               encoder, decoder_tanh, backend, check_inputs, tf32_split, seed)
        self.layer_names = ("encoder", *(f"hidden{i}" for i in range(len(self.hidden_dims))), "output")
        self._last_spikes: list = []
        self._accumulated: list[torch.Tensor] | None = None
        self._accumulated_samples = 0
        if device is not None:
            self.to(device)

    # ----------------------------------------------------------------------------------------
    @property
    def timesteps(self) -> int:
        return self._timesteps

    @timesteps.setter
    def timesteps(self, value: int) -> None:
        if not isinstance(value, int) or value < 1:
            raise ValueError(f"PopSAN: timesteps must be an int >= 1, got {value!r}")
        self._timesteps = value

    def synapse_weights(self) -> list[torch.Tensor]:
        """The weights the synapses compute with, detached (rounded to TF32 with `weight_tf32`): what exports
        must carry to reproduce the module."""
        return [(split_tf32(s.weight.detach())[0] if self.weight_tf32 else s.weight.detach()) for s in self.synapses]

    # ----------------------------------------------------------------------------------------
    def _forward_warp(self, obs: torch.Tensor) -> tuple[torch.Tensor, list[torch.Tensor]]:
        """Action and layer spikes from the whole-network Function (`warp_snn.network`)."""
        seed = self._bernoulli_seed() if self.encoding == "bernoulli" else None
        # the split weights are cached between updates, so the split costs no launches here: use it at any size
        rows = self.timesteps * obs.shape[0]
        split = use_tf32_split(rows, obs.device, self.tf32_split, min_rows=0)
        # the backward's split adds launches (splitting dL/dc, 3 products instead of 1): worth it only where
        # the GPU, not the launch rate, bounds the time (PPO minibatches: yes; a 4096-row call: no)
        split_backward = use_tf32_split(rows, obs.device, self.tf32_split)
        spec = NetworkSpec(self.timesteps, self.encoder_params.threshold, seed, self.lif, self.decoder_tanh, split,
                           split_backward, self.backward_tf32, self.weight_tf32)
        if len(self._splits) != len(self.synapses) or any(c.hi_only != self.weight_tf32 for c in self._splits):
            self._splits = [StackedSplit(hi_only=self.weight_tf32) for _ in self.synapses]

        def stack_weights():
            if not (split or self.weight_tf32):
                return None
            return [cache(s.weight) for cache, s in zip(self._splits, self.synapses)]

        params = [t for s in self.synapses for t in (s.weight, s.bias)]
        tensors = (obs, self.encoder_mean, self.encoder_std, self.decoder_weight, self.decoder_bias)
        if self._use_training_graph(obs):
            return self._training_graphs.run(*tensors, spec, stack_weights, params)
        return popsan_network(*tensors, spec, stack_weights(), params)

    def _use_training_graph(self, obs: torch.Tensor) -> bool:
        on_device = obs.is_cuda or self._training_graphs.emulate  # (emulated graphs: tests on the CPU)
        return (self.graph_training and on_device and torch.is_grad_enabled() and not obs.requires_grad
                and self.encoding == "deterministic" and len(self.hidden_dims) > 0
                and not (obs.is_cuda and torch.cuda.is_current_stream_capturing()) and self._spiking_trainable())

    def _spiking_trainable(self) -> bool:
        """Whether anything but the decoder trains: the captured backward runs through every layer, while with
        the spiking part frozen (`policy.frozen=[encoder,synapses]`) the eager one is the readout's alone."""
        return any(p.requires_grad for name, p in self.named_parameters() if not name.startswith("decoder_"))

    def _forward_torch(self, obs: torch.Tensor) -> list:
        generator = self._torch_generator() if self.encoding == "bernoulli" else None
        spikes = pop_encode_reference(obs, self.encoder_mean, self.encoder_std, self.timesteps,
                                      self.encoder_params.threshold, generator)
        synapses = self.synapses
        if self.weight_tf32:
            synapses = [functools.partial(_linear_tf32, s) for s in self.synapses]
        per_layer = spiking_mlp_reference(spikes, synapses, self.lif)
        return [spikes, *per_layer]

    def _use_graph(self, obs: torch.Tensor) -> bool:
        return (self.graph_inference and obs.is_cuda and self.backend == "warp" and not torch.is_grad_enabled()
                and self.encoding == "deterministic" and not torch.cuda.is_current_stream_capturing())

    def _graphed_forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Inference replayed from a CUDA graph captured once per batch size (the rollout's static loop).

        Parameters are read in place at every replay, so optimizer steps need no re-capture; moving the
        module (`.to`, `.cuda`) drops the graphs. Deterministic encoding only (a captured Bernoulli seed
        would repeat).
        """
        key = (obs.shape[0], obs.device, self.timesteps)
        entry = self._graphs.get(key)
        if entry is None:
            static_in = obs.clone()
            side = torch.cuda.Stream(device=obs.device)
            side.wait_stream(torch.cuda.current_stream(obs.device))
            with torch.cuda.stream(side):
                for _ in range(2):  # loads the kernels and records the launch commands before capture
                    self._eager_forward(static_in)
            torch.cuda.current_stream(obs.device).wait_stream(side)
            graph = torch.cuda.CUDAGraph()
            with torch.cuda.graph(graph):
                static_out, static_layers = self._eager_forward(static_in)
            entry = self._graphs[key] = (graph, static_in, static_out, static_layers)
        graph, static_in, static_out, static_layers = entry
        static_in.copy_(obs)
        graph.replay()
        self._record(static_layers)
        return static_out.clone()

    def __getstate__(self):
        state = self.__dict__.copy()
        # CUDA graphs and split caches do not copy or pickle
        state["_graphs"], state["_splits"], state["_training_graphs"] = {}, [], TrainingGraphs()
        return state

    def _apply(self, fn, *args, **kwargs):
        self._graphs = {}  # captured graphs hold the old parameter addresses
        self._training_graphs = TrainingGraphs()
        return super()._apply(fn, *args, **kwargs)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        obs = self._validate(obs)
        if self._use_graph(obs):
            return self._graphed_forward(obs)
        action, layers = self._eager_forward(obs)
        self._record(layers)
        return action

    def _eager_forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, list]:
        if self.backend == "warp":
            return self._forward_warp(obs)
        layers = self._forward_torch(obs)
        return self.decode(self._output_rates(layers)), layers

    def decode(self, rates: torch.Tensor) -> torch.Tensor:
        """Action mean (B, act_dim) from the output populations' firing rates (B, act_dim, pop_dim): the
        decoder alone, differentiable in its weight and bias (PPO's update on rates a rollout recorded)."""
        action = (rates * self.decoder_weight).sum(dim=-1) + self.decoder_bias
        return torch.tanh(action) if self.decoder_tanh else action

    def _output_rates(self, layers) -> torch.Tensor:
        spikes = layers[-1]
        total = spikes.sum(dim=0) if isinstance(spikes, torch.Tensor) else sum(spikes)
        return (total / self.timesteps).view(-1, self.act_dim, self.pop_dim)

    def output_rates(self) -> torch.Tensor:
        """The output populations' firing rates (B, act_dim, pop_dim) of the last forward, detached: what
        `decode` turns into its action mean."""
        if not self._last_spikes:
            raise RuntimeError("PopSAN.output_rates: no forward has run yet")
        return self._output_rates(self._last_spikes).detach()

    # ----------------------------------------------------------------------------------------
    def _record(self, layers) -> None:
        self._last_spikes = layers
        if self._accumulated is not None:
            counts = self._layer_counts(layers)
            self._accumulated = [a + c for a, c in zip(self._accumulated, counts)]
            self._accumulated_samples += self._batch_of(layers)

    @staticmethod
    def _batch_of(layers) -> int:
        first = layers[0]
        return int(first.shape[1]) if isinstance(first, torch.Tensor) else int(first[0].shape[0])

    @staticmethod
    def _layer_counts(layers) -> list[torch.Tensor]:
        return [(l.detach().sum() if isinstance(l, torch.Tensor) else sum(s.detach().sum() for s in l))
                for l in layers]

    def spike_counts(self) -> dict[str, torch.Tensor]:
        """Total spikes of each layer in the last forward (0-dim device tensors, no host sync)."""
        if not self._last_spikes:
            raise RuntimeError("PopSAN.spike_counts: no forward has run yet")
        return dict(zip(self.layer_names, self._layer_counts(self._last_spikes)))

    def firing_rates(self) -> dict[str, torch.Tensor]:
        """Mean spikes per neuron per timestep of each layer in the last forward."""
        batch = self._batch_of(self._last_spikes) if self._last_spikes else 0
        counts = self.spike_counts()
        return {name: counts[name] / (self.timesteps * batch * size)
                for name, size in zip(self.layer_names, self.layer_sizes)}

    def start_spike_accumulation(self) -> None:
        """Sum spike counts over every following forward (for energy estimates over a rollout)."""
        device = self.encoder_mean.device
        self._accumulated = [torch.zeros((), device=device) for _ in self.layer_names]
        self._accumulated_samples = 0

    def accumulated_firing_rates(self) -> dict[str, float]:
        if self._accumulated is None or self._accumulated_samples == 0:
            raise RuntimeError("PopSAN: call start_spike_accumulation() and run a forward first")
        n = self._accumulated_samples * self.timesteps
        return {name: float(c) / (n * size)
                for name, c, size in zip(self.layer_names, self._accumulated, self.layer_sizes)}

    def extra_repr(self) -> str:
        return (f"obs_dim={self.obs_dim}, act_dim={self.act_dim}, hidden_dims={self.hidden_dims}, "
                f"pop_dim={self.pop_dim}, timesteps={self.timesteps}, encoding={self.encoding!r}, "
                f"backend={self.backend!r}")
