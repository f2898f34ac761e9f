"""Zero-copy torch <-> Warp plumbing shared by the SNN kernels.

Launches go onto torch's current CUDA stream so they order correctly with the surrounding
torch work (and can be captured in a torch CUDA graph); array descriptors are built with
`return_ctype=True`, the cheapest way to hand a torch buffer to a kernel.
"""

from __future__ import annotations

import torch
import warp as wp

_streams: dict[int, wp.Stream] = {}
_initialised = False


def ensure_warp() -> None:
    global _initialised
    if not _initialised:
        wp.config.quiet = True
        wp.init()
        _initialised = True


def warp_device(device: torch.device) -> str:
    ensure_warp()
    if device.type == "cuda":
        return f"cuda:{device.index if device.index is not None else torch.cuda.current_device()}"
    if device.type == "cpu":
        return "cpu"
    raise ValueError(f"warp backend supports cpu and cuda tensors, got device {device}")


def warp_stream(device: torch.device) -> wp.Stream | None:
    """The Warp view of torch's current stream on `device` (None on the CPU)."""
    if device.type != "cuda":
        return None
    torch_stream = torch.cuda.current_stream(device)
    key = torch_stream.cuda_stream
    stream = _streams.get(key)
    if stream is None:
        stream = wp.stream_from_torch(torch_stream)
        _streams[key] = stream
    return stream


def as_warp(t: torch.Tensor):
    """Descriptor of a contiguous float32 tensor for a kernel argument (no copy)."""
    return wp.from_torch(t, requires_grad=False, return_ctype=True)


def launch(kernel, dim, inputs, device: torch.device) -> None:
    wp.launch(kernel, dim=dim, inputs=inputs, device=warp_device(device), stream=warp_stream(device))
