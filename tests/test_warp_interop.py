"""warp_snn.warp_interop.launch: replayed launch commands see new tensors, strides and scalars."""

from __future__ import annotations

import pytest
import torch
import warp as wp

from warp_snn.warp_interop import launch


@wp.kernel
def _scaled_copy(src: wp.array2d(dtype=float), scale: float, dst: wp.array2d(dtype=float)):
    i, j = wp.tid()
    dst[i, j] = scale * src[i, j]


def test_replays_follow_new_data_strides_and_scalars():
    device = torch.device("cpu")
    a = torch.arange(12, dtype=torch.float32).view(3, 4)
    out = torch.empty(3, 4)
    launch(_scaled_copy, (3, 4), [a, 2.0, out], device)  # records the command
    assert torch.equal(out, 2 * a)
    b, out2 = a + 100, torch.empty(3, 4)  # same shapes: only the data pointers change
    launch(_scaled_copy, (3, 4), [b, 2.0, out2], device)
    assert torch.equal(out2, 2 * b) and torch.equal(out, 2 * a)
    launch(_scaled_copy, (3, 4), [b, -1.0, out2], device)  # a new scalar
    assert torch.equal(out2, -b)
    wide = torch.arange(24, dtype=torch.float32).view(3, 8)
    strided = wide[:, ::2]  # same shape, other strides
    launch(_scaled_copy, (3, 4), [strided, 1.0, out2], device)
    assert torch.equal(out2, strided)
    launch(_scaled_copy, (3, 4), [a, 1.0, out2], device)  # and back to contiguous
    assert torch.equal(out2, a)


def test_non_float32_tensors_are_refused():
    with pytest.raises(TypeError, match="float32"):
        launch(_scaled_copy, (3, 4), [torch.zeros(3, 4, dtype=torch.float64), 1.0, torch.empty(3, 4)],
               torch.device("cpu"))
    launch(_scaled_copy, (2, 2), [torch.zeros(2, 2), 1.0, torch.empty(2, 2)], torch.device("cpu"))
    with pytest.raises(TypeError, match="float32"):  # on a replay too
        launch(_scaled_copy, (2, 2), [torch.zeros(2, 2), 1.0, torch.empty(2, 2, dtype=torch.float64)],
               torch.device("cpu"))
