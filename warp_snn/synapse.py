"""Synaptic products W s + b of all T x B spike rows at once, at fp32 accuracy on tensor cores.

Spikes are exactly 0 or 1, so on CUDA the product can run on TF32 tensor cores without losing fp32
accuracy: the weight is split into a TF32-representable high part (low 13 mantissa bits cleared) and
the remainder, W = W_hi + W_lo, and W s = W_hi s + W_lo s, each product exact up to the fp32
accumulation (the remainder keeps 11 of its 13 bits, an error below 2^-22 |W|). The backward splits
the real-valued upstream gradient the same way (3 products for dL/ds, 2 for dL/dW). On the CPU, and
with `tf32_split=False`, it is a plain fp32 `addmm`. `tf32=True` runs the backward's products instead as
single TF32 products (one each; ~1e-3 relative error on the gradients, the forward stays exact, so PPO's
rollout and update see the same actions).
"""

from __future__ import annotations

import contextlib

import torch

_MASK = -8192  # 0xFFFFE000 as int32: keep sign, exponent and the 10 mantissa bits TF32 holds


def split_tf32(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """x = hi + lo with hi exactly representable in TF32."""
    hi = (x.contiguous().view(torch.int32) & _MASK).view(torch.float32)
    return hi, x - hi


class _TF32Weight(torch.autograd.Function):
    """W_hi forward, identity backward: a network that computes with its weights rounded to TF32 while the
    optimizer keeps (and steps) the fp32 ones (the straight-through estimator of quantisation-aware training)."""

    @staticmethod
    def forward(ctx, weight):
        return split_tf32(weight)[0]

    @staticmethod
    def backward(ctx, grad):
        return grad


def tf32_weight(weight: torch.Tensor) -> torch.Tensor:
    """`weight` with the 13 low mantissa bits cleared (a TF32 number), gradients passed straight through."""
    return _TF32Weight.apply(weight)


class _TF32Scope:
    def __enter__(self):
        self.previous = torch.backends.cuda.matmul.allow_tf32
        torch.backends.cuda.matmul.allow_tf32 = True

    def __exit__(self, *exc):
        torch.backends.cuda.matmul.allow_tf32 = self.previous


def _plain_scope(tf32: bool):
    return _TF32Scope() if tf32 else contextlib.nullcontext()


def spike_linear_grads(grad_out: torch.Tensor, spikes: torch.Tensor, weight: torch.Tensor,
                       split: tuple[torch.Tensor, torch.Tensor] | None, need_spikes: bool, tf32: bool = False):
    """dL/dW (N, K) and, if `need_spikes`, dL/ds (M, K) of out = s W^T, from dL/dout (M, N).

    `split` = (W_hi, W_lo) runs the TF32-split products (3 for dL/ds, 2 for dL/dW); None one product each,
    in fp32, or with `tf32` in TF32.
    """
    if split is None:
        with _plain_scope(tf32):
            grad_weight = grad_out.t() @ spikes
            return grad_weight, (grad_out @ weight if need_spikes else None)
    g_hi, g_lo = split_tf32(grad_out)
    with _TF32Scope():
        grad_weight = g_hi.t() @ spikes
        grad_weight.addmm_(g_lo.t(), spikes)
    return grad_weight, (_input_grad_split(g_hi, g_lo, *split) if need_spikes else None)


def _input_grad_split(g_hi, g_lo, w_hi, w_lo) -> torch.Tensor:
    """(g_hi + g_lo)(w_hi + w_lo) in TF32 products, leaving out g_lo w_lo (below fp32 accuracy); `w_lo` None: a
    weight that is a TF32 number already (`weight_tf32`), 2 products."""
    with _TF32Scope():
        grad = g_hi @ w_hi
        if w_lo is not None:
            grad.addmm_(g_hi, w_lo)
        return grad.addmm_(g_lo, w_hi)


def input_grad(grad_out: torch.Tensor, weight: torch.Tensor, split: tuple[torch.Tensor, torch.Tensor] | None,
               tf32: bool = False):
    """dL/ds = dL/dout W of out = s W^T (TF32-split products when `split` = (W_hi, W_lo) is given, else one
    product, in TF32 with `tf32`)."""
    if split is None:
        with _plain_scope(tf32):
            return grad_out @ weight
    return _input_grad_split(*split_tf32(grad_out), *split)


class _SpikeLinearTF32(torch.autograd.Function):
    @staticmethod
    def forward(ctx, spikes, weight, bias):
        w_hi, w_lo = split_tf32(weight)
        with _TF32Scope():
            out = torch.addmm(bias, spikes, w_hi.t())
            out.addmm_(spikes, w_lo.t())
        ctx.save_for_backward(spikes, weight, w_hi, w_lo)
        return out

    @staticmethod
    def backward(ctx, grad_out):
        spikes, weight, w_hi, w_lo = ctx.saved_tensors
        grad_weight, grad_spikes = spike_linear_grads(grad_out, spikes, weight, (w_hi, w_lo),
                                                      ctx.needs_input_grad[0])
        grad_bias = grad_out.sum(dim=0) if ctx.needs_input_grad[2] else None
        return grad_spikes, (grad_weight if ctx.needs_input_grad[1] else None), grad_bias


class StackedSplit:
    """[W_hi; W_lo] (2N, K) of a weight, recomputed only when the weight changes (its version); with
    `hi_only` just W_hi (N, K), the weight a `weight_tf32` network computes with.

    One product s [W_hi; W_lo]^T gives both halves' currents side by side (M, 2N); rollouts call the
    actor many times between optimizer steps, so the split is paid once per update. Inside CUDA-graph
    capture the split is recomputed every call: a replay must read the current weights.
    """

    def __init__(self, hi_only: bool = False):
        self.hi_only = hi_only
        self._key = None
        self._stacked: torch.Tensor | None = None

    def __call__(self, weight: torch.Tensor) -> torch.Tensor:
        capturing = weight.is_cuda and torch.cuda.is_current_stream_capturing()
        key = (weight.data_ptr(), weight._version, tuple(weight.shape))
        if capturing or self._stacked is None or key != self._key:
            # a normal tensor even when filled during an inference-mode rollout: training saves it for backward
            with torch.inference_mode(False):
                halves = split_tf32(weight.detach())
                stacked = halves[0] if self.hi_only else torch.cat(halves)
            if capturing:
                return stacked
            self._key, self._stacked = key, stacked
        return self._stacked


# Below this many rows an eager forward is bound by launch overhead, not by the GEMM, and the split's
# extra launches cost more than the tensor cores save (measured on an H100: docs/benchmarks.md).
AUTO_SPLIT_MIN_ROWS = 65536


def use_tf32_split(rows: int, device: torch.device, tf32_split: bool | str,
                   min_rows: int = AUTO_SPLIT_MIN_ROWS) -> bool:
    """Whether products of `rows` spike rows on `device` take the TF32 split ("auto": from `min_rows`
    rows on, and always inside CUDA-graph capture)."""
    if device.type != "cuda" or tf32_split is False:
        return False
    if tf32_split == "auto":
        return rows >= min_rows or torch.cuda.is_current_stream_capturing()
    return bool(tf32_split)


def spike_linear(spikes: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor, tf32_split: bool | str = "auto"):
    """(M, K) spikes -> (M, N) currents W s + b at fp32 accuracy.

    `tf32_split`: True runs the TF32-split tensor-core products on CUDA, False plain fp32 cuBLAS;
    "auto" splits for large row counts and inside CUDA-graph capture, where the GPU, not the launch
    rate, bounds the time.
    """
    if use_tf32_split(spikes.shape[0], spikes.device, tf32_split):
        return _SpikeLinearTF32.apply(spikes, weight, bias)
    return torch.addmm(bias, spikes, weight.t())
