"""Terrain generation: the Warp kernel against a NumPy reference, and each type against its formula."""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp

from warp_terrain import TERRAIN_TYPES, Terrain, TerrainCfg, column_types
from warp_terrain.terrain import draw_tile_parameters

wp.config.quiet = True

ALL_TYPES = {name: 1.0 for name in TERRAIN_TYPES}
VS = 0.005


def small_cfg(**changes) -> TerrainCfg:
    """4 m tiles, 0.5 m border: small enough for the CPU, large enough for every formula."""
    base = dict(num_rows=4, num_cols=len(TERRAIN_TYPES), tile_length=4.0, tile_width=4.0, border=0.5,
                proportions=dict(ALL_TYPES), platform_size=1.0, stones_platform_size=1.0, pit_platform_size=2.0)  # fmt: skip
    base.update(changes)
    return TerrainCfg(**base)


def single_type_cfg(name: str, **changes) -> TerrainCfg:
    return small_cfg(num_cols=1, proportions={name: 1.0}, **changes)


def tile(terrain: Terrain, row: int, col: int = 0) -> np.ndarray:
    sx, sy = terrain.tile_slice(row, col)
    return terrain.heights_numpy()[sx, sy]


# ---------------------------------------------------------------- NumPy reference of generate.py
def quantize(h, vs):
    return np.floor(h / vs + 0.5) * vs


def reference_tile(cfg: TerrainCfg, host, r: int, c: int, gi0: int, gj0: int) -> np.ndarray | None:
    """Heights of tile (r, c) by the documented formulas (None for fractal: Warp's Perlin noise)."""
    hs, spx, spy = cfg.horizontal_scale, cfg.samples_per_tile_x, cfg.samples_per_tile_y
    k = np.arange(spx)[:, None].astype(np.float64)
    l = np.arange(spy)[None, :].astype(np.float64)
    name = TERRAIN_TYPES[host["tile_type"][r, c]]
    d = float(host["tile_difficulty"][r, c])
    edge = np.minimum(np.minimum(k, spx - k), np.minimum(l, spy - l)) * hs
    centre = np.maximum(np.abs(2 * k - spx) * 0.5, np.abs(2 * l - spy) * 0.5) * hs
    small = min(cfg.tile_length, cfg.tile_width)
    zeros = np.zeros((spx, spy))
    u, v = k * hs + zeros, l * hs + zeros
    if name == "flat":
        return zeros
    if name in ("slope_up", "slope_down", "rough_slope"):
        h = cfg.slope_max * d * np.minimum(edge, 0.5 * (small - cfg.platform_size)) + zeros
        if name == "slope_up":
            return -h
        if name == "slope_down":
            return h
        cells = int(round(cfg.rough_noise_downsample / hs))
        gi, gj = gi0 + k.astype(int) + 0 * l.astype(int), gj0 + l.astype(int) + 0 * k.astype(int)
        x0, y0 = gi // cells, gj // cells
        tx, ty, lat = (gi - x0 * cells) / cells, (gj - y0 * cells) / cells, host["lattice"].astype(np.float64)
        a = lat[x0, y0] * (1 - tx) + lat[x0 + 1, y0] * tx
        b = lat[x0, y0 + 1] * (1 - tx) + lat[x0 + 1, y0 + 1] * tx
        return quantize(h, cfg.vertical_scale) + np.floor(a * (1 - ty) + b * ty + 0.5) * cfg.vertical_scale
    if name in ("stairs_up", "stairs_down"):
        step = quantize(cfg.step_height_min + cfg.step_height_gain * d, cfg.vertical_scale)
        n_max = np.floor((small - cfg.platform_size) / (2 * cfg.step_width))
        h = step * np.minimum(np.floor(edge / cfg.step_width + 1e-4), n_max) + zeros
        return h if name == "stairs_down" else -h
    if name == "discrete":
        height = quantize(cfg.obstacle_height_min + cfg.obstacle_height_gain * d, cfg.vertical_scale)
        h = zeros.copy()
        for (u0, v0, u1, v1), s in zip(host["rects"][r, c, : cfg.num_obstacles], host["signs"][r, c]):
            h[(u >= u0) & (u < u1) & (v >= v0) & (v < v1)] = s * height
        h[centre < 0.5 * cfg.platform_size] = 0.0
        return h
    if name == "stepping_stones":
        s = cfg.stones_size_scale * (1.05 - d)
        pitch = s + (cfg.stones_gap_easy if d == 0.0 else cfg.stones_gap)
        mu, mv = u - np.floor(u / pitch + 1e-4) * pitch, v - np.floor(v / pitch + 1e-4) * pitch
        stone = (mu < s - 1e-4) & (mv < s - 1e-4)
        h = np.where(stone, 0.0, -cfg.void_depth)
        h[centre < 0.5 * cfg.stones_platform_size] = 0.0
        return h
    if name == "gap":
        half = 0.5 * cfg.platform_size
        return np.where((centre >= half) & (centre < half + cfg.gap_size_gain * d), -cfg.void_depth, 0.0)
    if name == "pit":
        return np.where(centre < 0.5 * cfg.pit_platform_size, -cfg.pit_depth_gain * d, 0.0)
    if name == "wave":
        amp = cfg.wave_amplitude_min + cfg.wave_amplitude_gain * d
        n = cfg.wave_num_waves
        return 0.5 * amp * (np.sin(2 * np.pi * n * k / spx) + np.sin(2 * np.pi * n * l / spy)) + zeros
    return None


def test_kernel_matches_numpy_reference_for_every_type():
    cfg = small_cfg(num_rows=3)
    terrain = Terrain(cfg, device="cpu")
    h = terrain.heights_numpy()
    host = draw_tile_parameters(cfg, terrain.nx, terrain.ny)
    b = cfg.border_samples
    assert h.shape == (3 * 40 + 2 * b, 12 * 40 + 2 * b)
    assert np.all(h[:b] == 0) and np.all(h[-b:] == 0) and np.all(h[:, :b] == 0) and np.all(h[:, -b:] == 0)
    checked = 0
    for r in range(cfg.num_rows):
        for c in range(cfg.num_cols):
            sx, sy = terrain.tile_slice(r, c)
            ref = reference_tile(cfg, host, r, c, sx.start, sy.start)
            if ref is None:
                continue
            got = h[sx, sy]
            ref = quantize(ref, VS)
            diff = np.abs(got - ref)
            # float32 vs float64 may round an exact half step differently: at most one step, rarely
            assert diff.max() <= VS * 1.01, (TERRAIN_TYPES[host["tile_type"][r, c]], r, diff.max())
            # wave: sin() values land on exact half steps at symmetric points (0.025 * 0.5 ...)
            share = 0.05 if TERRAIN_TYPES[host["tile_type"][r, c]] == "wave" else 0.002
            assert np.mean(diff > 1e-5) <= share, (TERRAIN_TYPES[host["tile_type"][r, c]], r)
            checked += 1
    assert checked == cfg.num_rows * (cfg.num_cols - 1)
    # heights are multiples of the vertical scale
    assert np.allclose(h / VS, np.round(h / VS), atol=1e-3)


def test_fractal_matches_fbm_of_warp_noise():
    """The fractal tile equals sum_o gain^o noise(seed o, p * f0 * lac^o) / sum gain^o, scaled by the amplitude."""

    @wp.kernel
    def octave_kernel(x: wp.array(dtype=float), y: wp.array(dtype=float), seed: int, octave: int, freq: float,
                      out: wp.array(dtype=float)):  # fmt: skip
        i = wp.tid()
        out[i] = wp.noise(wp.rand_init(seed, octave), wp.vec2(x[i] * freq, y[i] * freq))

    cfg = single_type_cfg("fractal", num_rows=2, seed=7, fractal_octaves=3, fractal_gain=0.6, fractal_lacunarity=2.5)
    terrain = Terrain(cfg, device="cpu")
    xs, ys = terrain.sample_xy()
    sx, sy = terrain.tile_slice(1, 0)
    gx, gy = np.meshgrid(xs[sx], ys[sy], indexing="ij")
    x = wp.array(gx.ravel().astype(np.float32), device="cpu")
    y = wp.array(gy.ravel().astype(np.float32), device="cpu")
    total, norm, weight, freq = np.zeros(gx.size), 0.0, 1.0, cfg.fractal_frequency
    for o in range(cfg.fractal_octaves):
        out = wp.zeros(gx.size, dtype=float, device="cpu")
        wp.launch(octave_kernel, dim=gx.size, inputs=[x, y, cfg.seed, o, freq], outputs=[out], device="cpu")
        total += weight * out.numpy()
        norm += weight
        weight *= cfg.fractal_gain
        freq *= cfg.fractal_lacunarity
    amp = cfg.fractal_amplitude_min + cfg.fractal_amplitude_gain * 0.5
    ref = quantize(amp * total / norm, VS).reshape(gx.shape)
    assert np.abs(tile(terrain, 1) - ref).max() <= VS * 1.01


# ---------------------------------------------------------------- geometry of each type
def test_stairs_rise_per_difficulty():
    for name, sign in (("stairs_down", 1.0), ("stairs_up", -1.0)):
        cfg = single_type_cfg(name)
        terrain = Terrain(cfg, device="cpu")
        for r in range(cfg.num_rows):
            d = r / cfg.num_rows
            line = tile(terrain, r)[: cfg.samples_per_tile_x // 2 + 1, cfg.samples_per_tile_y // 2]
            levels = np.unique(np.round(line / VS).astype(int))
            rises = np.diff(np.sort(levels)) * VS
            expected = round((0.05 + 0.18 * d) / VS) * VS
            n_steps = int(np.floor((4.0 - 1.0) / (2 * 0.31)))
            assert len(rises) == n_steps, (name, d, levels)
            assert np.allclose(rises, expected, atol=1e-6), (name, d, rises)
            assert np.isclose(line[-1], sign * n_steps * expected, atol=1e-6)  # the platform
            # steps along the line start every 0.31 m from the edge
            edges = np.flatnonzero(np.diff(line) != 0) + 1
            assert np.allclose(edges * 0.1, np.ceil(np.arange(1, n_steps + 1) * 0.31 / 0.1 - 1e-3) * 0.1, atol=1e-6)


def edge_distance_map(n: int) -> np.ndarray:
    """Chebyshev distance [m] of each sample of an n x n tile (0.1 m) to the tile boundary, as generate.py."""
    e = np.minimum(np.arange(n), n - np.arange(n))
    return np.minimum(e[:, None], e[None, :]) * 0.1


def test_slope_angle():
    edge = edge_distance_map(40)
    sloped = edge < 1.5 - 1e-6  # from the edge to the 1 m platform of a 4 m tile
    for name, sign in (("slope_down", 1.0), ("slope_up", -1.0), ("rough_slope", 1.0)):
        cfg = single_type_cfg(name)
        terrain = Terrain(cfg, device="cpu")
        for r in range(1, cfg.num_rows):
            d = r / cfg.num_rows
            t = tile(terrain, r)
            fit = np.polyfit(edge[sloped], t[sloped], 1)[0]  # rise per metre walked away from the edge
            tol = 0.01 if name == "rough_slope" else 0.002
            assert abs(fit - sign * 0.4 * d) < tol, (name, d, fit)
            line = t[:15, 20]  # the centre line, edge -> platform: the steepest direction
            if name != "rough_slope":
                assert np.allclose(np.diff(line), sign * 0.4 * d * 0.1, atol=1e-6)
            platform = t[16:25, 16:25]
            assert np.ptp(platform) <= (0.1 + 1e-6 if name == "rough_slope" else 1e-6)
            if name == "rough_slope":
                noise = t - quantize(0.4 * d * np.minimum(edge, 1.5), VS)
                assert np.abs(noise).max() <= 0.05 + 2 * VS and noise.std() > 0.01


def test_discrete_obstacle_heights():
    cfg = single_type_cfg("discrete", num_rows=4, tile_length=8.0, tile_width=8.0, platform_size=3.0)
    terrain = Terrain(cfg, device="cpu")
    for r in range(cfg.num_rows):
        d = r / cfg.num_rows
        h = round((0.05 + 0.2 * d) / VS) * VS
        t = tile(terrain, r)
        values = set(np.round(np.unique(t) / VS).astype(int).tolist())
        assert values <= {-round(h / VS), 0, round(h / VS)}, (d, values)
        assert np.mean(t != 0) > 0.3  # 20 rectangles of 1-2 m cover a good share of the 64 m^2 tile
        assert np.all(t[26:55, 26:55] == 0)  # the 3 m platform


def test_obstacle_rectangles_are_1_to_2_m():
    cfg = single_type_cfg("discrete", tile_length=8.0, tile_width=8.0)
    host = draw_tile_parameters(cfg, 10, 10)
    rects = host["rects"][..., : cfg.num_obstacles, :]
    sizes = rects[..., 2:] - rects[..., :2]
    assert rects.shape[-2] == 20
    assert np.all(sizes >= 1.0 - 1e-5) and np.all(sizes <= 2.0 + 1e-5)
    assert np.all(rects[..., :2] >= 0) and np.all(rects[..., 2] <= 8.0 + 1e-5) and np.all(rects[..., 3] <= 8.0 + 1e-5)
    assert set(np.unique(host["signs"]).tolist()) == {-1.0, 1.0}


def runs(mask: np.ndarray) -> list[tuple[bool, int]]:
    """Run-length encoding of a boolean line."""
    edges = np.flatnonzero(np.diff(mask.astype(int))) + 1
    bounds = np.r_[0, edges, len(mask)]
    return [(bool(mask[a]), int(b - a)) for a, b in zip(bounds[:-1], bounds[1:])]


def test_stepping_stone_sizes_and_gaps():
    hs = 0.025
    cfg = single_type_cfg("stepping_stones", num_rows=4, horizontal_scale=hs, border=0.1, tile_length=6.0,
                          tile_width=6.0, stones_platform_size=1.0)  # fmt: skip
    terrain = Terrain(cfg, device="cpu")
    for r in range(cfg.num_rows):
        d = r / cfg.num_rows
        size = 1.5 * (1.05 - d)
        gap = 0.05 if d == 0 else 0.1
        t = tile(terrain, r)
        line = t[:, int(0.5 * size / hs)] == 0.0  # through the middle of the first row of stones
        rl = runs(line)[1:-1]  # drop the partial runs at the tile edges
        stones = [n * hs for on, n in rl if on]
        gaps = [n * hs for on, n in rl if not on]
        assert stones and gaps
        assert np.allclose(stones, size, atol=hs + 1e-6), (d, stones)
        assert np.allclose(gaps, gap, atol=hs + 1e-6), (d, gaps)
        assert np.isclose(t.min(), -cfg.void_depth)


def test_gap_width_and_pit_depth():
    cfg = single_type_cfg("gap", platform_size=1.0)
    terrain = Terrain(cfg, device="cpu")
    for r in range(cfg.num_rows):
        d = r / cfg.num_rows
        line = tile(terrain, r)[:, 20]
        width = np.sum(line[:20] < 0) * 0.1  # one side of the ring, from the edge to the centre
        assert abs(width - 1.0 * d) <= 0.1 + 1e-6, (d, width)
        assert np.all(line[16:25] == 0)
    cfg = single_type_cfg("pit", pit_platform_size=3.0)
    terrain = Terrain(cfg, device="cpu")
    for r in range(cfg.num_rows):
        d = r / cfg.num_rows
        t = tile(terrain, r)
        depth = quantize(1.0 * d, VS)
        assert np.isclose(t.min(), -depth, atol=1e-6)
        assert np.allclose(t[6:35, 6:35], -depth, atol=1e-6)  # the 3 m x 3 m pit
        assert np.all(t[:5] == 0) and np.all(t[:, 36:] == 0)
        assert np.isclose(terrain.tile_origins[r, 0, 2].item(), -depth, atol=1e-6)  # spawn in the pit


def test_fractal_roughness_grows_with_difficulty():
    cfg = single_type_cfg("fractal", num_rows=5)
    terrain = Terrain(cfg, device="cpu")
    stds, amps = [], []
    for r in range(cfg.num_rows):
        d = r / cfg.num_rows
        t = tile(terrain, r)
        amp = cfg.fractal_amplitude_min + cfg.fractal_amplitude_gain * d
        assert np.abs(t).max() <= amp + VS
        stds.append(np.std(t))
        amps.append(amp)
    # std is proportional to the amplitude up to the differing noise patches: check monotone in d
    # on the same patch by regenerating with all rows at one place
    assert stds[-1] > 3 * stds[0]
    one = cfg.replace(num_rows=1, curriculum=False, fractal_amplitude_min=0.1)  # one tile, same noise patch
    easy = Terrain(one.replace(random_difficulties=(0.0,)), device="cpu")
    hard = Terrain(one.replace(random_difficulties=(0.9,)), device="cpu")
    ratio = np.std(tile(hard, 0)) / np.std(tile(easy, 0))
    expected = (0.1 + 0.3 * 0.9) / 0.1
    assert abs(ratio - expected) / expected < 0.15, ratio


def test_flat_and_wave():
    t = Terrain(single_type_cfg("flat"), device="cpu")
    assert np.all(t.heights_numpy() == 0)
    cfg = single_type_cfg("wave")
    w = Terrain(cfg, device="cpu")
    for r in range(cfg.num_rows):
        amp = 0.05 + 0.15 * r / cfg.num_rows
        assert abs(np.abs(tile(w, r)).max() - amp) <= 0.02 * amp + VS


# ---------------------------------------------------------------- layout, origins, determinism
def test_legged_gym_column_layout():
    types = column_types(TerrainCfg())
    assert types == (["slope_up", "slope_down"] + ["rough_slope"] * 2 + ["stairs_up"] * 7 + ["stairs_down"] * 5
                     + ["discrete"] * 4)  # fmt: skip
    cfg = small_cfg(proportions={"pit": 1.0, "gap": 0.0, "stairs_up": 1.0}, num_cols=4)
    assert column_types(cfg) == ["stairs_up", "stairs_up", "pit", "pit"]


def test_world_frame_and_tile_origins():
    cfg = small_cfg(num_rows=2)
    terrain = Terrain(cfg, device="cpu")
    b = 0.5
    assert terrain.border == pytest.approx(b)
    assert terrain.size_x == pytest.approx(2 * 4.0 + 2 * b)
    assert terrain.size_y == pytest.approx(12 * 4.0 + 2 * b)
    x, y = terrain.sample_xy()
    assert x[0] == pytest.approx(-b) and y[5] == pytest.approx(5 * 0.1 - b)
    h = terrain.heights_numpy()
    origins = terrain.tile_origins.numpy()
    assert origins.shape == (2, 12, 3)
    for r in range(2):
        for c in range(12):
            cx, cy = (r + 0.5) * 4.0, (c + 0.5) * 4.0
            assert origins[r, c, 0] == pytest.approx(cx) and origins[r, c, 1] == pytest.approx(cy)
            i = (x >= cx - 1.0 - 1e-6) & (x < cx + 1.0 - 1e-6)  # the central 2 m x 2 m
            j = (y >= cy - 1.0 - 1e-6) & (y < cy + 1.0 - 1e-6)
            assert i.sum() == 20 and j.sum() == 20
            assert origins[r, c, 2] == pytest.approx(h[np.ix_(i, j)].max(), abs=1e-6)


def test_random_difficulty_mode():
    cfg = small_cfg(curriculum=False, random_difficulties=(0.5, 0.75, 0.9), num_cols=3, proportions={"pit": 1.0})
    terrain = Terrain(cfg, device="cpu")
    values = np.unique(terrain.tile_difficulty)
    assert np.all(np.min(np.abs(values[:, None] - np.array([0.5, 0.75, 0.9])[None, :]), axis=1) < 1e-6)
    for r in range(cfg.num_rows):
        for c in range(cfg.num_cols):
            d = float(terrain.tile_difficulty[r, c])
            assert tile(terrain, r, c).min() == pytest.approx(-quantize(d, VS), abs=1e-6)


def test_determinism_per_seed():
    a = Terrain(small_cfg(num_rows=2, seed=3), device="cpu").heights_numpy()
    b = Terrain(small_cfg(num_rows=2, seed=3), device="cpu").heights_numpy()
    c = Terrain(small_cfg(num_rows=2, seed=4), device="cpu").heights_numpy()
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


@pytest.mark.skipif(not wp.is_cuda_available(), reason="CUDA not available")
def test_cpu_and_cuda_agree():
    cfg = small_cfg(num_rows=3, seed=11)
    cpu = Terrain(cfg, device="cpu")
    gpu = Terrain(cfg, device="cuda:0")
    diff = np.abs(cpu.heights_numpy() - gpu.heights_numpy())
    assert diff.max() <= VS * 1.01
    assert np.mean(diff > 1e-6) < 0.01
    assert np.allclose(cpu.tile_origins.numpy(), gpu.tile_origins.cpu().numpy(), atol=VS * 1.01)


def test_plane_terrain():
    terrain = Terrain(TerrainCfg(mesh_type="plane", num_rows=3, num_cols=4), device="cpu")
    assert terrain.heights.shape == (2, 2) and np.all(terrain.heights_numpy() == 0)
    assert terrain.tile_origins.shape == (3, 4, 3)
    assert np.all(terrain.tile_origins[..., 2].numpy() == 0)
    assert terrain.heights_torch.data_ptr() == terrain.heights.ptr


def test_heights_torch_is_a_view():
    terrain = Terrain(small_cfg(num_rows=1, num_cols=2, proportions={"stairs_up": 1.0}), device="cpu")
    assert terrain.heights_torch.shape == (terrain.nx, terrain.ny)
    assert terrain.heights_torch.data_ptr() == terrain.heights.ptr
    assert np.array_equal(terrain.heights_torch.numpy(), terrain.heights_numpy())


# ---------------------------------------------------------------- configuration errors
@pytest.mark.parametrize(
    "changes, field",
    [
        (dict(num_rows=0), "num_rows"),
        (dict(num_cols=-2), "num_cols"),
        (dict(tile_length=-8.0), "tile_length"),
        (dict(tile_width=0.0), "tile_width"),
        (dict(horizontal_scale=0.0), "horizontal_scale"),
        (dict(vertical_scale=-0.1), "vertical_scale"),
        (dict(border=-1.0), "border"),
        (dict(step_width=0.0), "step_width"),
        (dict(proportions={"stairs_up": 0.0, "flat": 0.0}), "all proportions are zero"),
        (dict(proportions={"lava": 1.0}), "lava"),
        (dict(proportions={"flat": -1.0}), "proportions['flat']"),
        (dict(mesh_type="trimesh2"), "mesh_type"),
        (dict(tile_length=8.05), "tile_length"),
        (dict(platform_size=9.0), "platform_size"),
        (dict(curriculum=False, random_difficulties=(1.5,)), "random_difficulties"),
    ],
)
def test_bad_config_names_the_field(changes, field):
    with pytest.raises(ValueError, match=field.replace("[", r"\[").replace("]", r"\]")):
        TerrainCfg(**changes)


def test_cfg_overrides_parser():
    from warp_terrain.config import cfg_from_overrides

    cfg, extra = cfg_from_overrides(
        ["num_rows=4", "curriculum=false", "proportions=stairs_up:2,pit", "random_difficulties=0.1,0.2", "device=cpu"],
        extras=("device",),
    )
    assert cfg.num_rows == 4 and cfg.curriculum is False
    assert cfg.proportions == {"stairs_up": 2.0, "pit": 1.0}
    assert cfg.random_difficulties == (0.1, 0.2) and extra == {"device": "cpu"}
    with pytest.raises(ValueError, match="unknown option 'rows'"):
        cfg_from_overrides(["rows=3"])
    with pytest.raises(ValueError, match="num_rows"):
        cfg_from_overrides(["num_rows=-3"])
