"""Synaptic products W s + b of all T x B spike rows at once, at fp32 accuracy on tensor cores.

Spikes are exactly 0 or 1, so on CUDA the product can run on TF32 tensor cores without losing fp32
accuracy: the weight is split into a TF32-representable high part (low 13 mantissa bits cleared) and
the remainder, W = W_hi + W_lo, and W s = W_hi s + W_lo s, each product exact up to the fp32
accumulation (the remainder keeps 11 of its 13 bits, an error below 2^-22 |W|). The backward splits
the real-valued upstream gradient the same way (3 products for dL/ds, 2 for dL/dW). On the CPU, and
with `tf32_split=False`, it is a plain fp32 `addmm`.
"""

from __future__ import annotations

import torch

_MASK = -8192  # 0xFFFFE000 as int32: keep sign, exponent and the 10 mantissa bits TF32 holds


def split_tf32(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """x = hi + lo with hi exactly representable in TF32."""
    hi = (x.contiguous().view(torch.int32) & _MASK).view(torch.float32)
    return hi, x - hi


class _TF32Scope:
    def __enter__(self):
        self.previous = torch.backends.cuda.matmul.allow_tf32
        torch.backends.cuda.matmul.allow_tf32 = True

    def __exit__(self, *exc):
        torch.backends.cuda.matmul.allow_tf32 = self.previous


class _SpikeLinearTF32(torch.autograd.Function):
    @staticmethod
    def forward(ctx, spikes, weight, bias):
        w_hi, w_lo = split_tf32(weight)
        with _TF32Scope():
            out = torch.addmm(bias, spikes, w_hi.t())
            out.addmm_(spikes, w_lo.t())
        ctx.save_for_backward(spikes, w_hi, w_lo)
        return out

    @staticmethod
    def backward(ctx, grad_out):
        spikes, w_hi, w_lo = ctx.saved_tensors
        g_hi, g_lo = split_tf32(grad_out)
        grad_spikes = grad_weight = grad_bias = None
        with _TF32Scope():
            if ctx.needs_input_grad[0]:
                grad_spikes = g_hi @ w_hi
                grad_spikes.addmm_(g_hi, w_lo).addmm_(g_lo, w_hi)
            if ctx.needs_input_grad[1]:
                grad_weight = g_hi.t() @ spikes
                grad_weight.addmm_(g_lo.t(), spikes)
        if ctx.needs_input_grad[2]:
            grad_bias = grad_out.sum(dim=0)
        return grad_spikes, grad_weight, grad_bias


# Below this many rows an eager forward is bound by launch overhead, not by the GEMM, and the split's
# extra launches cost more than the tensor cores save (measured on an H100: docs/benchmarks.md).
AUTO_SPLIT_MIN_ROWS = 65536


def use_tf32_split(spikes: torch.Tensor, tf32_split: bool | str) -> bool:
    if not spikes.is_cuda or tf32_split is False:
        return False
    if tf32_split == "auto":
        return spikes.shape[0] >= AUTO_SPLIT_MIN_ROWS or torch.cuda.is_current_stream_capturing()
    return bool(tf32_split)


def spike_linear(spikes: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor, tf32_split: bool | str = "auto"):
    """(M, K) spikes -> (M, N) currents W s + b at fp32 accuracy.

    `tf32_split`: True runs the TF32-split tensor-core products on CUDA, False plain fp32 cuBLAS;
    "auto" splits for large row counts and inside CUDA-graph capture, where the GPU, not the launch
    rate, bounds the time.
    """
    if use_tf32_split(spikes, tf32_split):
        return _SpikeLinearTF32.apply(spikes, weight, bias)
    return torch.addmm(bias, spikes, weight.t())
