"""warp_snn: population-coded spiking actors (PopSAN) as fused, differentiable Warp kernels."""

from .energy import EnergyTable, energy_table
from .functional import lif_multistep, pop_encode
from .multistage import MultiStagePopSAN
from .multistage_energy import multistage_energy_table
from .nir_export import to_nir
from .params import EncoderParams, LIFParams
from .popsan import PopSAN
from .reference import lif_multistep_reference, pop_encode_reference
from .shrinking import temporal_shrink, temporal_shrink_reference

__all__ = [
    "EncoderParams",
    "EnergyTable",
    "LIFParams",
    "MultiStagePopSAN",
    "PopSAN",
    "energy_table",
    "lif_multistep",
    "lif_multistep_reference",
    "multistage_energy_table",
    "pop_encode",
    "pop_encode_reference",
    "temporal_shrink",
    "temporal_shrink_reference",
    "to_nir",
]
