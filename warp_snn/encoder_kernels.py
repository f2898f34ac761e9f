"""Warp kernels of the Gaussian population encoder, fused over all T timesteps.

One thread per (sample, observation dimension, population neuron). The forward computes the
stimulation A = exp(-(o - mu)^2 / (2 sigma^2)) once and generates all T spikes from it; the
backward runs the matching reverse-time scan of the straight-through gradient and emits the
per-sample terms from which torch reduces the gradients of o, mu and sigma.
"""

from __future__ import annotations

import warp as wp


@wp.func
def gaussian_stimulation(o: float, mu: float, sigma: float) -> float:
    z = (o - mu) / sigma
    return wp.exp(-0.5 * z * z)


@wp.kernel
def pop_encode_forward(
    obs: wp.array2d(dtype=float),
    mean: wp.array2d(dtype=float),
    std: wp.array2d(dtype=float),
    timesteps: int,
    threshold: float,
    bernoulli: int,
    seed: int,
    stimulation: wp.array2d(dtype=float),
    spikes: wp.array3d(dtype=float),
):
    """Spike trains of all T steps from A = exp(-(o - mu)^2 / 2 sigma^2), computed once.

    bernoulli = 0: regular trains, v += A; spike = [v > threshold]; v -= threshold * spike (soft reset).
    bernoulli = 1: spike ~ Bernoulli(A) at every step, from a counter-based RNG per neuron and `seed`.
    """
    b, d, p = wp.tid()
    pop = mean.shape[1]
    n = d * pop + p
    a = gaussian_stimulation(obs[b, d], mean[d, p], std[d, p])
    stimulation[b, n] = a
    state = wp.rand_init(seed, b * mean.shape[0] * pop + n)
    v = float(0.0)
    for t in range(timesteps):
        s = float(0.0)
        if bernoulli != 0:
            if wp.randf(state) < a:
                s = 1.0
        else:
            v = v + a
            if v > threshold:
                s = 1.0
            v = v - threshold * s
        spikes[t, b, n] = s


@wp.kernel
def pop_encode_backward(
    obs: wp.array2d(dtype=float),
    mean: wp.array2d(dtype=float),
    std: wp.array2d(dtype=float),
    stimulation: wp.array2d(dtype=float),
    grad_spikes: wp.array3d(dtype=float),
    timesteps: int,
    carry: float,
    grad_mean_terms: wp.array3d(dtype=float),
    grad_std_terms: wp.array3d(dtype=float),
):
    """dL/dA by the reverse scan g_v[t] = g_s[t] + carry * g_v[t+1], dL/dA = sum_t g_v[t].

    `carry` is 1 - threshold for the deterministic encoder (the soft reset passes the
    straight-through gradient back into v) and 0 for the Bernoulli encoder (dL/dA = sum_t g_s[t]).
    Writes u = dL/dmu per sample (dL/do = -sum_p u) and dL/dsigma per sample.
    """
    b, d, p = wp.tid()
    pop = mean.shape[1]
    n = d * pop + p
    g_v = float(0.0)
    g_a = float(0.0)
    for i in range(timesteps):
        t = timesteps - 1 - i
        g_v = grad_spikes[t, b, n] + carry * g_v
        g_a = g_a + g_v
    sigma = std[d, p]
    diff = obs[b, d] - mean[d, p]
    u = g_a * stimulation[b, n] * diff / (sigma * sigma)
    grad_mean_terms[b, d, p] = u
    grad_std_terms[b, d, p] = u * diff / sigma
