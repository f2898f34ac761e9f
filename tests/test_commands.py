"""Velocity commands: each component is its own uniform draw (the kernel alone, many envs, CPU)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import warp as wp

from tasks import commands as cmd_mod

wp.config.quiet = True
N = 4096


def sample(heading_mode: int, small_threshold: float = 0.0) -> np.ndarray:
    commands = wp.zeros((N, 4), dtype=float, device="cpu")
    wp.launch(
        cmd_mod.command_kernel, dim=N, device="cpu",
        inputs=[wp.ones(N, dtype=wp.bool, device="cpu"), wp.zeros(N, dtype=wp.int32, device="cpu"), 500,
                wp.array([wp.quat_identity()] * N, dtype=wp.quat, device="cpu"), wp.vec2(-1.0, 1.0),
                wp.vec2(-0.5, 0.5), wp.vec2(-1.0, 1.0), wp.vec2(-math.pi, math.pi), small_threshold, heading_mode,
                0.5, 1234],
        outputs=[commands],
    )  # fmt: skip
    return commands.numpy()


@pytest.mark.parametrize("heading_mode", [0, 1])
def test_components_are_independent_uniform_draws(heading_mode):
    c = sample(heading_mode)
    drawn = c[:, [0, 1, 3 if heading_mode else 2]]  # v_x, v_y, then the heading or the yaw rate
    corr = np.corrcoef(drawn.T)
    assert np.abs(corr[np.triu_indices(3, 1)]).max() < 0.05, corr  # 0.05 is ~3 sigma at N = 4096
    for column, (lo, hi) in zip(drawn.T, [(-1.0, 1.0), (-0.5, 0.5), (-math.pi, math.pi) if heading_mode else
                                          (-1.0, 1.0)]):
        assert lo <= column.min() and column.max() < hi
        assert abs(column.mean() - 0.5 * (lo + hi)) < 0.05 * (hi - lo)
    if heading_mode:  # identity base: yaw rate = clip(0.5 * heading, range)
        np.testing.assert_allclose(c[:, 2], np.clip(0.5 * c[:, 3], -1.0, 1.0), atol=1e-6)


def test_small_linear_commands_are_zeroed():
    c = sample(0, small_threshold=0.3)
    small = np.hypot(c[:, 0], c[:, 1]) <= 0.3
    assert small.any() and (c[:, 2] != 0).any()
    zeroed = (c[:, 0] == 0) & (c[:, 1] == 0)
    assert zeroed.sum() > 0 and (np.hypot(c[~zeroed, 0], c[~zeroed, 1]) > 0.3).all()
