"""Warp kernels of temporal shrinking: T_in timesteps of a stage's output -> T_out timesteps.

With O (T_in, B, N) the stage's output spikes, p[b, t] = mean_n O[t, b, n] their population mean
and W (T_out, T_in) learnable,

    alpha[b, u, t] = softmax_t(W[u, t] * p[b, t])          (every row sums to 1)
    I[u, b, n]     = sum_t alpha[b, u, t] * O[t, b, n]     (a convex combination of the T_in steps)

The forward is three small launches (population mean per (b, t), softmax per (b, u), mixing per
(b, n)); the backward mirrors them. The weight gradient is emitted as per-sample terms that torch
reduces over the batch, so no atomics are needed and the sum is deterministic.
"""

from __future__ import annotations

import warp as wp


@wp.kernel
def population_mean(spikes: wp.array3d(dtype=float), pop_mean: wp.array2d(dtype=float)):
    """p[b, t] = mean_n O[t, b, n]; one thread per (b, t)."""
    b, t = wp.tid()
    n_neurons = spikes.shape[2]
    total = float(0.0)
    for n in range(n_neurons):
        total = total + spikes[t, b, n]
    pop_mean[b, t] = total / float(n_neurons)


@wp.kernel
def shrink_softmax(
    weight: wp.array2d(dtype=float),
    pop_mean: wp.array2d(dtype=float),
    alpha: wp.array3d(dtype=float),
):
    """alpha[b, u, :] = softmax_t(W[u, t] p[b, t]), max-subtracted; one thread per (b, u)."""
    b, u = wp.tid()
    t_in = weight.shape[1]
    z_max = weight[u, 0] * pop_mean[b, 0]
    for t in range(1, t_in):
        z_max = wp.max(z_max, weight[u, t] * pop_mean[b, t])
    total = float(0.0)
    for t in range(t_in):
        e = wp.exp(weight[u, t] * pop_mean[b, t] - z_max)
        alpha[b, u, t] = e
        total = total + e
    for t in range(t_in):
        alpha[b, u, t] = alpha[b, u, t] / total


@wp.kernel
def shrink_mix_forward(
    spikes: wp.array3d(dtype=float),
    alpha: wp.array3d(dtype=float),
    mixed: wp.array3d(dtype=float),
):
    """I[u, b, n] = sum_t alpha[b, u, t] O[t, b, n]; one thread per (b, n)."""
    b, n = wp.tid()
    t_out = alpha.shape[1]
    t_in = alpha.shape[2]
    for u in range(t_out):
        acc = float(0.0)
        for t in range(t_in):
            acc = acc + alpha[b, u, t] * spikes[t, b, n]
        mixed[u, b, n] = acc


@wp.kernel
def shrink_alpha_grad(
    grad_mixed: wp.array3d(dtype=float),
    spikes: wp.array3d(dtype=float),
    grad_alpha: wp.array3d(dtype=float),
):
    """dL/dalpha[b, u, t] = sum_n G[u, b, n] O[t, b, n]; one thread per (b, u, t)."""
    b, u, t = wp.tid()
    acc = float(0.0)
    for n in range(spikes.shape[2]):
        acc = acc + grad_mixed[u, b, n] * spikes[t, b, n]
    grad_alpha[b, u, t] = acc


@wp.kernel
def shrink_softmax_backward(
    weight: wp.array2d(dtype=float),
    pop_mean: wp.array2d(dtype=float),
    alpha: wp.array3d(dtype=float),
    grad_alpha: wp.array3d(dtype=float),
    grad_weight_terms: wp.array3d(dtype=float),
    grad_pop_mean: wp.array2d(dtype=float),
):
    """Softmax backward dz = alpha (g - <alpha, g>) with z = W p; one thread per sample b.

    Writes the per-sample dL/dW[u, t] = dz[u, t] p[b, t] and dL/dp[b, t] = sum_u dz[u, t] W[u, t].
    """
    b = wp.tid()
    t_out = weight.shape[0]
    t_in = weight.shape[1]
    for t in range(t_in):
        grad_pop_mean[b, t] = 0.0
    for u in range(t_out):
        dot = float(0.0)
        for t in range(t_in):
            dot = dot + alpha[b, u, t] * grad_alpha[b, u, t]
        for t in range(t_in):
            dz = alpha[b, u, t] * (grad_alpha[b, u, t] - dot)
            grad_weight_terms[b, u, t] = dz * pop_mean[b, t]
            grad_pop_mean[b, t] = grad_pop_mean[b, t] + dz * weight[u, t]


@wp.kernel
def shrink_spikes_backward(
    grad_mixed: wp.array3d(dtype=float),
    alpha: wp.array3d(dtype=float),
    grad_pop_mean: wp.array2d(dtype=float),
    grad_spikes: wp.array3d(dtype=float),
):
    """dL/dO[t, b, n] = sum_u alpha[b, u, t] G[u, b, n] + dL/dp[b, t] / N; one thread per (b, n)."""
    b, n = wp.tid()
    t_out = alpha.shape[1]
    t_in = alpha.shape[2]
    inv_n = 1.0 / float(grad_spikes.shape[2])
    for t in range(t_in):
        acc = grad_pop_mean[b, t] * inv_n
        for u in range(t_out):
            acc = acc + alpha[b, u, t] * grad_mixed[u, b, n]
        grad_spikes[t, b, n] = acc
