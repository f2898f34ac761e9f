"""What every population-coded spiking actor shares: argument checks, the encoder / synapse /
decoder parameters, input validation, the backend switch and the Bernoulli-encoder random streams.

`PopSAN` and `MultiStagePopSAN` build on it; only their forward passes differ.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import nn

from .params import EncoderParams, LIFParams

BACKENDS = ("warp", "torch")
ENCODINGS = ("deterministic", "bernoulli")


class PopulationActorBase(nn.Module):
    def _setup_population(self, obs_dim: int, act_dim: int, hidden_dims: Sequence[int], pop_dim: int,
                          mean_range: tuple[float, float], std_init: float, encoding: str, lif: LIFParams,
                          encoder: EncoderParams, decoder_tanh: bool, backend: str, check_inputs: bool,
                          tf32_split: bool | str, seed: int) -> None:
        """Check the common arguments and create `encoder_mean`, `encoder_std` (obs_dim, pop_dim),
        `synapses` (encoder -> hidden... -> output population) and the per-action decoder."""
        name = type(self).__name__
        for arg, value in (("obs_dim", obs_dim), ("act_dim", act_dim), ("pop_dim", pop_dim)):
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"{name}: {arg} must be a positive int, got {value!r}")
        if any((not isinstance(h, int)) or h < 1 for h in hidden_dims):
            raise ValueError(f"{name}: hidden_dims must be positive ints, got {tuple(hidden_dims)}")
        if mean_range[0] >= mean_range[1]:
            raise ValueError(f"{name}: mean_range must be increasing, got {mean_range}")
        if std_init <= 0:
            raise ValueError(f"{name}: std_init must be > 0, got {std_init}")
        if encoding not in ENCODINGS:
            raise ValueError(f"{name}: encoding must be one of {ENCODINGS}, got {encoding!r}")
        self.obs_dim, self.act_dim, self.pop_dim = obs_dim, act_dim, pop_dim
        self.hidden_dims = tuple(hidden_dims)
        self.backend = backend
        self.encoding = encoding
        self.lif = lif
        self.encoder_params = encoder
        self.decoder_tanh = decoder_tanh
        self.check_inputs = check_inputs
        self.tf32_split = tf32_split
        self.seed = int(seed)
        self._calls = 0
        self._generator: torch.Generator | None = None

        means = torch.linspace(mean_range[0], mean_range[1], pop_dim).repeat(obs_dim, 1)
        self.encoder_mean = nn.Parameter(means)
        self.encoder_std = nn.Parameter(torch.full((obs_dim, pop_dim), float(std_init)))
        sizes = self.layer_sizes
        self.synapses = nn.ModuleList(nn.Linear(a, b) for a, b in zip(sizes[:-1], sizes[1:]))
        bound = self.decoder_init_bound
        self.decoder_weight = nn.Parameter(torch.empty(act_dim, pop_dim).uniform_(-bound, bound))
        self.decoder_bias = nn.Parameter(torch.empty(act_dim).uniform_(-bound, bound))

    @property
    def decoder_init_bound(self) -> float:
        return 1.0 / math.sqrt(self.pop_dim)  # grouped-conv default init of the PopSAN decoder

    @property
    def layer_sizes(self) -> tuple[int, ...]:
        """Neurons per spiking layer: encoder population, hidden layers, output population."""
        return (self.obs_dim * self.pop_dim, *self.hidden_dims, self.act_dim * self.pop_dim)

    @property
    def backend(self) -> str:
        return self._backend

    @backend.setter
    def backend(self, value: str) -> None:
        if value not in BACKENDS:
            raise ValueError(f"{type(self).__name__}: backend must be one of {BACKENDS}, got {value!r}")
        self._backend = value

    def _validate(self, obs) -> torch.Tensor:
        name = type(self).__name__
        if not isinstance(obs, torch.Tensor):
            raise TypeError(f"{name} expects a torch.Tensor of observations, got {type(obs).__name__}")
        if not obs.is_floating_point():
            raise TypeError(f"{name} expects floating-point observations, got dtype {obs.dtype}")
        if obs.dim() != 2 or obs.shape[1] != self.obs_dim:
            raise ValueError(f"{name} expects observations of shape (batch, {self.obs_dim}), got {tuple(obs.shape)}")
        param_device = self.encoder_mean.device
        if obs.device != param_device:
            raise ValueError(f"{name}: observations are on {obs.device} but the parameters are on {param_device}")
        if self.check_inputs and not bool(torch.isfinite(obs).all()):
            raise ValueError(f"{name}: observations contain NaN or inf")
        return obs.to(self.encoder_mean.dtype)

    def _bernoulli_seed(self) -> int:
        """A fresh seed per forward for the Warp encoder's counter-based RNG (reproducible from `seed`)."""
        self._calls += 1
        return (self.seed * 1_000_003 + self._calls) & 0x7FFFFFFF

    def _torch_generator(self) -> torch.Generator:
        device = self.encoder_mean.device
        if self._generator is None or self._generator.device != device:
            self._generator = torch.Generator(device=device)
            self._generator.manual_seed(self.seed)
        return self._generator
