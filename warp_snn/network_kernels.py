"""Warp kernels of PopSAN's layer recurrences as the whole-network forward/backward uses them.

The synaptic products of a layer arrive as one matrix product of all T x B rows without the bias,
in `halves` column blocks (2 when the TF32 weight split computed W_hi s and W_lo s in one product);
these kernels add the blocks and the bias while they run the LIF recurrence, so no separate add or
bias launch is needed. The output population's pass also writes the firing rates for the decoder, and
its backward starts from dL/d(action). Rows are ordered t * B + b, i.e. (T, B, N) tensors viewed as (T * B, N).
"""

from __future__ import annotations

import warp as wp


@wp.func
def layer_input(currents: wp.array2d(dtype=float), bias: wp.array(dtype=float), halves: int, r: int, n: int,
                width: int) -> float:
    x = bias[n] + currents[r, n]
    if halves == 2:
        x = x + currents[r, width + n]
    return x


@wp.func
def lif_step(x: float, c: float, v: float, s: float, current_decay: float, voltage_decay: float,
             threshold: float) -> wp.vec3:
    """One forward step: (c, v, o) at t from the input x_t and (c, v, o) at t - 1."""
    c_t = current_decay * c + x
    v_t = voltage_decay * v * (1.0 - s) + c_t
    o_t = float(0.0)
    if v_t > threshold:
        o_t = 1.0
    return wp.vec3(c_t, v_t, o_t)


@wp.kernel
def lif_layer_forward(
    currents: wp.array2d(dtype=float),
    bias: wp.array(dtype=float),
    halves: int,
    timesteps: int,
    current_decay: float,
    voltage_decay: float,
    threshold: float,
    store_voltage: int,
    write_rates: int,
    spikes: wp.array2d(dtype=float),
    voltage: wp.array2d(dtype=float),
    rates: wp.array2d(dtype=float),
):
    """One layer over all T: c = dc c + x_t; v = dv v (1 - o_{t-1}) + c; o = [v > V_th].

    One thread per (sample, neuron). For the output population (`write_rates`) it also writes the
    firing rate spikes / T of every neuron, which `decode_rates` turns into the action.
    """
    b, n = wp.tid()
    batch = spikes.shape[0] // timesteps
    width = spikes.shape[1]
    state = wp.vec3(0.0, 0.0, 0.0)
    count = float(0.0)
    for t in range(timesteps):
        r = t * batch + b
        state = lif_step(layer_input(currents, bias, halves, r, n, width), state[0], state[1], state[2],
                         current_decay, voltage_decay, threshold)
        spikes[r, n] = state[2]
        if store_voltage != 0:
            voltage[r, n] = state[1]
        count = count + state[2]
    if write_rates != 0:
        rates[b, n] = count / float(timesteps)


@wp.kernel
def decode_rates(
    rates: wp.array2d(dtype=float),
    decoder_weight: wp.array2d(dtype=float),
    decoder_bias: wp.array(dtype=float),
    use_tanh: int,
    action: wp.array2d(dtype=float),
):
    """action[b, a] = sum_p w[a, p] rate[b, a * pop + p] + bias[a], tanh optional; one thread per (b, a)."""
    b, a = wp.tid()
    pop = decoder_weight.shape[1]
    acc = float(0.0)
    for p in range(pop):
        acc = acc + decoder_weight[a, p] * rates[b, a * pop + p]
    y = acc + decoder_bias[a]
    if use_tanh != 0:
        y = wp.tanh(y)
    action[b, a] = y


@wp.func
def lif_reverse_scan(grad_out: float, v: float, threshold: float, half_width: float, voltage_decay: float,
                     current_decay: float, g_v_next: float, g_c_next: float) -> wp.vec2:
    """One reverse-time step of the LIF recurrence: returns (g_v, g_c) at t from those at t + 1."""
    s = float(0.0)
    if v > threshold:
        s = 1.0
    # o_t feeds v_{t+1} through the reset factor: dv_{t+1}/do_t = -dv * v_t
    g_o = grad_out - g_v_next * voltage_decay * v
    h = float(0.0)
    if wp.abs(v - threshold) < half_width:
        h = 1.0
    g_v = g_o * h + g_v_next * voltage_decay * (1.0 - s)
    return wp.vec2(g_v, g_v + g_c_next * current_decay)


@wp.kernel
def lif_layer_backward(
    grad_spikes: wp.array2d(dtype=float),
    voltage: wp.array2d(dtype=float),
    timesteps: int,
    current_decay: float,
    voltage_decay: float,
    threshold: float,
    half_width: float,
    encoder_carry: float,
    weighted_sum: int,
    grad_currents: wp.array2d(dtype=float),
    grad_weighted: wp.array2d(dtype=float),
):
    """dL/d(input current) of every row from dL/d(spikes), by the reverse scan over t.

    For the first hidden layer (`weighted_sum` = 1) it also writes sum_t w_t dL/dc_t per sample, with
    w_t = sum_{j <= t} carry^j: the encoder's reverse scan folded forward, so that dL/dA of the encoder
    is this (B, N) sum times W (one product of B rows instead of T x B).
    """
    b, n = wp.tid()
    batch = voltage.shape[0] // timesteps
    g = wp.vec2(0.0, 0.0)
    acc = float(0.0)
    for i in range(timesteps):
        t = timesteps - 1 - i
        r = t * batch + b
        g = lif_reverse_scan(grad_spikes[r, n], voltage[r, n], threshold, half_width, voltage_decay,
                             current_decay, g[0], g[1])
        grad_currents[r, n] = g[1]
        if weighted_sum != 0:
            w = float(0.0)
            power = float(1.0)
            for j in range(t + 1):
                w = w + power
                power = power * encoder_carry
            acc = acc + w * g[1]
    if weighted_sum != 0:
        grad_weighted[b, n] = acc


@wp.kernel
def lif_output_decode_backward(
    grad_action: wp.array2d(dtype=float),
    action: wp.array2d(dtype=float),
    use_tanh: int,
    decoder_weight: wp.array2d(dtype=float),
    voltage: wp.array2d(dtype=float),
    timesteps: int,
    current_decay: float,
    voltage_decay: float,
    threshold: float,
    half_width: float,
    grad_currents: wp.array2d(dtype=float),
):
    """Output population backward from dL/d(action): every step's spike gets w[a, p] g_a / T."""
    b, n = wp.tid()
    pop = decoder_weight.shape[1]
    a = n // pop
    p = n - a * pop
    g_a = grad_action[b, a]
    if use_tanh != 0:
        y = action[b, a]
        g_a = g_a * (1.0 - y * y)
    g_s = g_a * decoder_weight[a, p] / float(timesteps)
    batch = voltage.shape[0] // timesteps
    g = wp.vec2(0.0, 0.0)
    for i in range(timesteps):
        r = (timesteps - 1 - i) * batch + b
        g = lif_reverse_scan(g_s, voltage[r, n], threshold, half_width, voltage_decay, current_decay, g[0], g[1])
        grad_currents[r, n] = g[1]
