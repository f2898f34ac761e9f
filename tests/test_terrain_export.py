"""Pictures, USD export, the tools/terrain.py command line and the benchmark entry point."""

from __future__ import annotations

import os

import numpy as np
import pytest
import warp as wp

from tool_loader import load_tool

from warp_terrain import Terrain, TerrainCfg
from warp_terrain.export import cropped_heights, heightfield_mesh

wp.config.quiet = True


def test_heightfield_mesh_matches_heights():
    h = np.arange(12, dtype=np.float32).reshape(3, 4)
    x, y = np.array([0.0, 0.1, 0.2]), np.array([5.0, 5.1, 5.2, 5.3])
    v, f = heightfield_mesh(h, x, y)
    assert v.shape == (12, 3) and f.shape == (2 * 2 * 3, 3)
    assert np.allclose(v[:, 2], h.ravel()) and np.allclose(v[5, :2], [0.1, 5.1])
    # counter-clockwise from above: every triangle's normal points up
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    flat = np.c_[a[:, :2], np.zeros(len(a))], np.c_[b[:, :2], np.zeros(len(a))], np.c_[c[:, :2], np.zeros(len(a))]
    assert np.all(np.cross(flat[1] - flat[0], flat[2] - flat[0])[:, 2] > 0)
    v2, _ = heightfield_mesh(h, x, y, stride=2)
    assert v2.shape == (2 * 3, 3)  # rows 0, 2; columns 0, 2, 3 (the last one is kept)


def test_tool_preview_and_usd(tmp_path, capsys):
    tool = load_tool("terrain")
    png, usda = str(tmp_path / "grid.png"), str(tmp_path / "grid.usda")
    args = ["num_rows=2", "num_cols=3", "tile_length=4", "tile_width=4", "border=2", "platform_size=1",
            "proportions=stairs_up,pit,fractal", "pit_platform_size=2", "device=cpu"]  # fmt: skip
    assert tool.main(["preview", png, *args, "dpi=60"]) == 0
    with open(png, "rb") as fh:
        assert fh.read(8) == b"\x89PNG\r\n\x1a\n"
    assert tool.main(["usd", usda, *args, "keep_border=0.5"]) == 0
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(usda)
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/Terrain/Mesh"))
    points = np.array(mesh.GetPointsAttr().Get())
    terrain = Terrain(TerrainCfg(num_rows=2, num_cols=3, tile_length=4.0, tile_width=4.0, border=2.0, platform_size=1.0,
                                 proportions={"stairs_up": 1.0, "pit": 1.0, "fractal": 1.0}, pit_platform_size=2.0))  # fmt: skip
    h, x, y = cropped_heights(terrain, keep_border=0.5)
    assert points.shape == (h.size, 3)
    assert np.allclose(points[:, 2], h.ravel(), atol=1e-6)
    assert points[:, 0].min() == pytest.approx(-0.5, abs=1e-5) and points[:, 1].min() == pytest.approx(-0.5, abs=1e-5)
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z
    assert len(mesh.GetFaceVertexCountsAttr().Get()) == 2 * (h.shape[0] - 1) * (h.shape[1] - 1)
    assert tool.main(["preview"]) == 2  # usage
    assert tool.main(["--help"]) == 0
    assert tool.main(["bogus=1", png]) == 2
    assert tool.main(["preview", png, "rows=3"]) == 2
    err = capsys.readouterr().err
    assert "no output path" in err and "unknown command 'bogus=1'" in err and "unknown option 'rows'" in err
    assert tool.main([]) == 2 and "no command" in capsys.readouterr().err


def test_benchmark_runs(capsys):
    from warp_terrain import benchmark

    assert benchmark.main(["num_envs=16", "reps=3", "warmup=1", "num_rows=2", "num_cols=2", "device=cpu"]) == 0
    out = capsys.readouterr().out
    assert "CPU" in out and "HeightScanner.sample 16 envs x 187 points" in out and "us" in out
