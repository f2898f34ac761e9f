"""Height sampling: the Warp kernel against a NumPy bilinear reference, including off-map points."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import warp as wp

from warp_terrain import HeightScanner, Terrain, TerrainCfg

wp.config.quiet = True


@pytest.fixture(scope="module")
def terrain() -> Terrain:
    cfg = TerrainCfg(num_rows=2, num_cols=3, tile_length=4.0, tile_width=4.0, border=0.5, platform_size=1.0, seed=5,
                     proportions={"rough_slope": 1.0, "stairs_down": 1.0, "discrete": 1.0})  # fmt: skip
    return Terrain(cfg, device="cpu")


def reference_heights(h: np.ndarray, x: np.ndarray, y: np.ndarray, border: float, hs: float) -> np.ndarray:
    """Bilinear interpolation with the grid coordinate clamped to the map (float64)."""
    nx, ny = h.shape
    fx = np.clip((x + border) / hs, 0, nx - 1)
    fy = np.clip((y + border) / hs, 0, ny - 1)
    i0 = np.minimum(np.floor(fx).astype(int), nx - 2)
    j0 = np.minimum(np.floor(fy).astype(int), ny - 2)
    tx, ty = fx - i0, fy - j0
    a = h[i0, j0] * (1 - tx) + h[i0 + 1, j0] * tx
    b = h[i0, j0 + 1] * (1 - tx) + h[i0 + 1, j0 + 1] * tx
    return a * (1 - ty) + b * ty


def yaw_quat_xyzw(yaw: np.ndarray, roll: np.ndarray | None = None) -> np.ndarray:
    """Quaternion (xyzw) of R = Rz(yaw) Rx(roll)."""
    roll = np.zeros_like(yaw) if roll is None else roll
    cz, sz, cx, sx = np.cos(yaw / 2), np.sin(yaw / 2), np.cos(roll / 2), np.sin(roll / 2)
    return np.stack([cz * sx, sz * sx, sz * cx, cz * cx], axis=1)


def test_default_pattern_is_legged_gym_grid(terrain):
    scanner = HeightScanner(terrain, 3, "cpu")
    assert scanner.num_points == 187
    pts = scanner.points_body.numpy()
    assert pts.shape == (187, 3) and np.all(pts[:, 2] == 0)
    # x outer (17 values -0.8..0.8), y inner (11 values -0.5..0.5), 0.1 m apart
    assert np.allclose(pts[:11, 0], -0.8) and np.allclose(pts[:11, 1], np.linspace(-0.5, 0.5, 11), atol=1e-6)
    assert np.allclose(np.unique(pts[:, 0]), np.linspace(-0.8, 0.8, 17), atol=1e-6)
    custom = HeightScanner(terrain, 2, "cpu", x_points=[0.0, 0.5], y_points=[-0.2, 0.0, 0.2])
    assert custom.num_points == 6 and custom.sample(torch.zeros(2, 3), torch.tensor([[0, 0, 0, 1.0]] * 2)).shape == (2, 6)


def test_sampler_matches_reference_at_random_points_and_yaws(terrain):
    rng = np.random.default_rng(0)
    n = 64
    scanner = HeightScanner(terrain, n, "cpu")
    # positions over the map and well beyond it (off-map points are clamped to the border)
    pos = np.stack([rng.uniform(-3.0, terrain.size_x + 2.0, n), rng.uniform(-3.0, terrain.size_y + 2.0, n),
                    rng.uniform(0.2, 1.0, n)], axis=1).astype(np.float32)  # fmt: skip
    yaw = rng.uniform(-np.pi, np.pi, n)
    roll = rng.uniform(-0.3, 0.3, n)  # roll must not change the pattern: yaw only
    quat = yaw_quat_xyzw(yaw, roll).astype(np.float32)
    # pass strided views of a root-state-like tensor, as an env does
    root = torch.zeros((n, 13))
    root[:, :3] = torch.from_numpy(pos)
    root[:, 3:7] = torch.from_numpy(quat)
    out = scanner.sample(root[:, :3], root[:, 3:7])
    pts = scanner.points_body.numpy()[:, :2].astype(np.float64)
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    wx = pos[:, :1] + c * pts[None, :, 0] - s * pts[None, :, 1]
    wy = pos[:, 1:2] + s * pts[None, :, 0] + c * pts[None, :, 1]
    ref = reference_heights(terrain.heights_numpy().astype(np.float64), wx, wy, terrain.border, 0.1)
    assert out.shape == (n, 187)
    assert np.abs(out.numpy() - ref).max() < 2e-5
    off = (wx < -terrain.border) | (wy < -terrain.border) | (wx > terrain.size_x) | (wy > terrain.size_y)
    assert off.any() and (~off).any()  # both cases were exercised
    assert np.abs(out.numpy()[off]).max() == 0.0  # clamped onto the flat border
    # same tensor object each call, rewritten in place
    moved = root.clone()
    moved[:, 0] += 0.37
    out2 = scanner.sample(moved[:, :3], moved[:, 3:7])
    assert out2 is out
    ref2 = reference_heights(terrain.heights_numpy().astype(np.float64), wx + 0.37, wy, terrain.border, 0.1)
    assert np.abs(out2.numpy() - ref2).max() < 2e-5
    # a new tensor at another address is picked up (the recorded launch is rebuilt)
    assert np.abs(scanner.sample(root[:, :3].clone(), root[:, 3:7].clone()).numpy() - ref).max() < 2e-5


def test_sampler_exact_on_grid_points_and_clamped_off_map():
    cfg = TerrainCfg(num_rows=1, num_cols=1, tile_length=2.0, tile_width=2.0, border=0.2, platform_size=0.0,
                     proportions={"slope_down": 1.0}, curriculum=False, random_difficulties=(0.5,))  # fmt: skip
    terrain = Terrain(cfg, device="cpu")
    h = terrain.heights_numpy()
    scanner = HeightScanner(terrain, 1, "cpu", x_points=[0.0], y_points=[0.0])
    xs, ys = terrain.sample_xy()
    xy = np.stack(np.meshgrid(xs, ys, indexing="ij"), -1).reshape(-1, 2)
    got = scanner.heights_at(torch.from_numpy(xy.astype(np.float32))).numpy().reshape(h.shape)
    assert np.abs(got - h).max() < 1e-6
    # beyond each edge the value of the nearest edge point
    far = torch.tensor([[-50.0, 0.5], [50.0, 0.5], [0.5, -50.0], [0.5, 50.0], [50.0, 50.0]])
    j = int(round((0.5 + 0.2) / 0.1))
    expected = [h[0, j], h[-1, j], h[j, 0], h[j, -1], h[-1, -1]]
    assert np.allclose(scanner.heights_at(far).numpy(), expected, atol=1e-6)
    # midway between two samples: the mean (bilinear), not the minimum of neighbours
    mid = scanner.heights_at(torch.tensor([[xs[7] + 0.05, ys[9]]])).item()
    assert mid == pytest.approx(0.5 * (h[7, 9] + h[8, 9]), abs=1e-6)
    base = torch.tensor([[xs[7], ys[9], 0.5]])
    assert scanner.sample(base, torch.tensor([[0.0, 0.0, 0.0, 1.0]])).item() == pytest.approx(h[7, 9], abs=1e-6)


def test_yaw_rotates_the_pattern():
    cfg = TerrainCfg(num_rows=1, num_cols=1, tile_length=4.0, tile_width=4.0, border=0.5, platform_size=1.0,
                     proportions={"slope_down": 1.0}, curriculum=False, random_difficulties=(0.5,))  # fmt: skip
    terrain = Terrain(cfg, device="cpu")
    scanner = HeightScanner(terrain, 2, "cpu", x_points=[1.0], y_points=[0.0])
    pos = torch.tensor([[0.5, 2.0, 0.3], [0.5, 2.0, 0.3]])  # near the x = 0 edge of the pyramid, centre line
    quat = torch.from_numpy(yaw_quat_xyzw(np.array([0.0, np.pi / 2])).astype(np.float32))
    out = scanner.sample(pos, quat).numpy()[:, 0]
    direct = scanner.heights_at(torch.tensor([[1.5, 2.0], [0.5, 3.0]])).numpy()
    assert np.allclose(out, direct, atol=1e-6)
    assert out[0] > out[1]  # walking +x climbs the pyramid faster than +y from this point


def test_bad_inputs():
    cfg = TerrainCfg(num_rows=1, num_cols=1, tile_length=2.0, tile_width=2.0, border=0.2, platform_size=0.0)
    terrain = Terrain(cfg, device="cpu")
    scanner = HeightScanner(terrain, 4, "cpu")
    with pytest.raises(ValueError, match="4 envs"):
        scanner.sample(torch.zeros(3, 3), torch.zeros(3, 4))
    with pytest.raises(ValueError, match="base_quat"):
        scanner.sample(torch.zeros(4, 3), torch.zeros(4, 3))
    with pytest.raises(ValueError, match="num_envs"):
        HeightScanner(terrain, 0, "cpu")
    # float64 / non-contiguous inputs are converted
    out = scanner.sample(torch.zeros(4, 3, dtype=torch.float64), torch.tensor([[0, 0, 0, 1.0]] * 4, dtype=torch.float64))
    assert out.shape == (4, 187) and out.dtype == torch.float32


def test_plane_samples_zero():
    terrain = Terrain(TerrainCfg(mesh_type="plane"), device="cpu")
    scanner = HeightScanner(terrain, 2, "cpu")
    out = scanner.sample(torch.tensor([[3.0, -7.0, 0.4], [100.0, 5.0, 0.4]]), torch.tensor([[0, 0, 0, 1.0]] * 2))
    assert torch.all(out == 0)


@pytest.mark.skipif(not wp.is_cuda_available(), reason="CUDA not available")
def test_cuda_sampler_matches_cpu(terrain):
    gpu = Terrain(terrain.cfg, device="cuda:0")
    rng = np.random.default_rng(1)
    n = 256
    pos = torch.from_numpy(rng.uniform(-1, 10, (n, 3)).astype(np.float32))
    quat = torch.from_numpy(yaw_quat_xyzw(rng.uniform(-3, 3, n)).astype(np.float32))
    a = HeightScanner(terrain, n, "cpu").sample(pos, quat)
    b = HeightScanner(gpu, n, "cuda:0").sample(pos.cuda(), quat.cuda())
    assert torch.allclose(a, b.cpu(), atol=0.0051)
