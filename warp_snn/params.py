"""Neuron constants of PopSAN (Tang et al. 2020), as used by the paper's rsl_rl actor."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class LIFParams:
    """Current-based LIF constants.

    c_t = current_decay * c_{t-1} + W s_t + b
    v_t = voltage_decay * v_{t-1} * (1 - o_{t-1}) + c_t
    o_t = [v_t > threshold]; surrogate dO/dv = 1 where |v - threshold| < surrogate_half_width.
    """

    current_decay: float = 0.5
    voltage_decay: float = 0.75
    threshold: float = 0.5
    surrogate_half_width: float = 0.5

    def __post_init__(self):
        for name in ("current_decay", "voltage_decay"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"LIFParams.{name} must lie in [0, 1], got {value}")
        if self.surrogate_half_width <= 0.0:
            raise ValueError(f"LIFParams.surrogate_half_width must be > 0, got {self.surrogate_half_width}")


@dataclass(frozen=True)
class EncoderParams:
    """Population encoder constants: spike threshold of the deterministic pseudo-neuron."""

    threshold: float = 0.999
