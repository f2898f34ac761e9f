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


def spike_linear(spikes: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor, tf32_split: bool = True):
    """(M, K) spikes -> (M, N) currents W s + b (fp32 accuracy; TF32 tensor cores on CUDA)."""
    if tf32_split and spikes.is_cuda:
        return _SpikeLinearTF32.apply(spikes, weight, bias)
    return torch.addmm(bias, spikes, weight.t())
