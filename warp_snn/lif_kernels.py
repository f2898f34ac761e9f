"""Warp kernels of the multi-step current-based LIF recurrence, fused over all T timesteps.

The synaptic products W s_t + b of all T x B rows are computed beforehand in one matrix
product; these kernels only run the per-neuron recurrence, one thread per (sample, neuron),
looping over time in registers. The backward is the reverse-time scan of the same recurrence
with the rectangular surrogate dO/dv = [|v - V_th| < half_width].
"""

from __future__ import annotations

import warp as wp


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
    c = float(0.0)
    v = float(0.0)
    s = float(0.0)
    for t in range(timesteps):
        c = current_decay * c + synaptic_input[t, m]
        v = voltage_decay * v * (1.0 - s) + c
        s = 0.0
        if v > threshold:
            s = 1.0
        spikes[t, m] = s
        if store_voltage != 0:
            voltage[t, m] = v


@wp.kernel
def lif_multistep_backward(
    grad_spikes: wp.array2d(dtype=float),
    voltage: wp.array2d(dtype=float),
    timesteps: int,
    current_decay: float,
    voltage_decay: float,
    threshold: float,
    half_width: float,
    grad_input: wp.array2d(dtype=float),
):
    """Reverse scan; the reset factor (1 - o_{t-1}) is differentiated through the surrogate too."""
    m = wp.tid()
    g_v_next = float(0.0)
    g_c_next = float(0.0)
    for i in range(timesteps):
        t = timesteps - 1 - i
        v = voltage[t, m]
        s = float(0.0)
        if v > threshold:
            s = 1.0
        # o_t feeds v_{t+1} through the reset factor: dv_{t+1}/do_t = -dv * v_t
        g_o = grad_spikes[t, m] - g_v_next * voltage_decay * v
        h = float(0.0)
        if wp.abs(v - threshold) < half_width:
            h = 1.0
        g_v = g_o * h + g_v_next * voltage_decay * (1.0 - s)
        g_c = g_v + g_c_next * current_decay
        grad_input[t, m] = g_c
        g_v_next = g_v
        g_c_next = g_c
