"""warp_snn: population-coded spiking actors (PopSAN) as fused, differentiable Warp kernels."""

from .energy import EnergyTable, energy_table
from .functional import lif_multistep, pop_encode
from .params import EncoderParams, LIFParams
from .popsan import PopSAN
from .reference import lif_multistep_reference, pop_encode_reference

__all__ = [
    "EncoderParams",
    "EnergyTable",
    "LIFParams",
    "PopSAN",
    "energy_table",
    "lif_multistep",
    "lif_multistep_reference",
    "pop_encode",
    "pop_encode_reference",
]
