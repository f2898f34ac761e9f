"""Warp kernels of the multi-step current-based LIF recurrence, fused over all T timesteps.

The synaptic products W s_t + b of all T x B rows are computed beforehand in one matrix
product; these kernels only run the per-neuron recurrence, one thread per (sample, neuron),
looping over time in registers. Its backward is `network_kernels.lif_layer_backward` (the same
memory layout with B = 1).
"""

from __future__ import annotations

import warp as wp

from .network_kernels import lif_step


@wp.kernel
def lif_multistep_forward(
    synaptic_input: wp.array2d(dtype=float),
    timesteps: int,
    current_decay: float,
    voltage_decay: float,
    threshold: float,
    store_voltage: int,
    spikes: wp.array2d(dtype=float),
    voltage: wp.array2d(dtype=float),
):
    """c = dc c + x_t; v = dv v (1 - o_{t-1}) + c; o = [v > V_th]. Arrays are (T, B * N).

    The voltages are kept for the backward only when `store_voltage` is set (not in inference,
    which saves a third of the kernel's memory traffic).
    """
    m = wp.tid()
    state = wp.vec3(0.0, 0.0, 0.0)
    for t in range(timesteps):
        state = lif_step(synaptic_input[t, m], state[0], state[1], state[2], current_decay, voltage_decay,
                         threshold)
        spikes[t, m] = state[2]
        if store_voltage != 0:
            voltage[t, m] = state[1]
