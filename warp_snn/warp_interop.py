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


def _slot_key(value):
    """What a recorded argument slot holds: (shape, strides) for a tensor, the value for a scalar."""
    return (value.shape, value.stride()) if isinstance(value, torch.Tensor) else value


def _require_float32(kernel, index: int, value: torch.Tensor) -> None:
    if value.dtype != torch.float32:
        raise TypeError(f"{kernel.key}: argument {index} is {value.dtype}; the kernels take float32")


def launch(kernel, dim, inputs, device: torch.device) -> None:
    """Launch `kernel` on torch's current stream; `inputs` are float32 torch tensors (passed zero-copy) and
    scalars, in the kernel's argument order.

    The first launch of a (kernel, shape, device) records a launch command; later ones replay it and touch
    only what changed: a tensor of the recorded shape and strides gets its data pointer written into the
    recorded descriptor in place, a scalar is re-packed only when its value differs. That skips nearly all
    of wp.launch's and wp.from_torch's per-call Python work, which bounds the eager SNN at 4096 envs.
    """
    dim = dim if isinstance(dim, tuple) else (dim,)
    key = (kernel, dim, device)
    entry = _launches.get(key)
    if entry is None:
        for index, value in enumerate(inputs):
            if isinstance(value, torch.Tensor):
                _require_float32(kernel, index, value)
        args = [as_warp(v) if isinstance(v, torch.Tensor) else v for v in inputs]
        cmd = wp.launch(kernel, dim=dim, inputs=args, device=warp_device(device), record_cmd=True)
        entry = _launches[key] = (cmd, [_slot_key(v) for v in inputs])
    else:
        cmd, recorded = entry
        params = cmd.params
        for index, value in enumerate(inputs):
            if isinstance(value, torch.Tensor):
                _require_float32(kernel, index, value)
                slot = _slot_key(value)
                if slot == recorded[index]:
                    params[index + 1].data = value.data_ptr()
                else:
                    cmd.set_param_at_index_from_ctype(index, as_warp(value))
                    recorded[index] = slot
            elif value != recorded[index]:
                cmd.set_param_at_index_from_ctype(index, value)
                recorded[index] = value
    cmd.launch(stream=warp_stream(device))
