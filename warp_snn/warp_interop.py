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


_launches: dict = {}


def launch(kernel, dim, inputs, device: torch.device) -> None:
    """Launch `kernel`, replaying a recorded launch command when one exists for this kernel, shape and
    device: only the argument slots are rewritten, which skips most of wp.launch's per-call Python work
    (the eager SNN forward is bound by launch overhead at 4096 envs)."""
    dim = dim if isinstance(dim, tuple) else (dim,)
    key = (kernel, dim, device)
    cmd = _launches.get(key)
    if cmd is None:
        cmd = wp.launch(kernel, dim=dim, inputs=inputs, device=warp_device(device), record_cmd=True)
        _launches[key] = cmd
    else:
        for index, value in enumerate(inputs):
            cmd.set_param_at_index_from_ctype(index, value)
    cmd.launch(stream=warp_stream(device))
