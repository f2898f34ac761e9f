"""Warp kernels that generate the terrain heightfield: one thread per sample, all tiles at once.

Every sub-terrain height is a pure function of the sample's integer position inside its tile,
the tile's difficulty d in [0, 1) and a few host-drawn per-tile parameters (obstacle rectangles,
the rough-slope noise lattice). Those are drawn once with NumPy's seeded Generator, so the CPU
and the CUDA kernels see the same numbers; only the fractal type calls Warp's Perlin noise
(`wp.noise`), whose last bits may differ between devices. Heights are quantised to multiples
of the vertical scale, like legged_gym's int16 heightfield, so both devices agree within one
vertical step.

Tile-local geometry: a tile has `spx x spy` samples; sample (k, l) sits at u = k * hs, v = l * hs
from the tile's corner; the tile centre is at (L / 2, W / 2).
"""

from __future__ import annotations

import warp as wp

# Integer ids; must match config.TERRAIN_TYPES.
FLAT = wp.constant(0)
SLOPE_UP = wp.constant(1)
SLOPE_DOWN = wp.constant(2)
ROUGH_SLOPE = wp.constant(3)
STAIRS_UP = wp.constant(4)
STAIRS_DOWN = wp.constant(5)
DISCRETE = wp.constant(6)
STEPPING_STONES = wp.constant(7)
GAP = wp.constant(8)
PIT = wp.constant(9)
FRACTAL = wp.constant(10)
WAVE = wp.constant(11)

ORIGIN_WINDOW = 2.0  # side of the central square whose max height sets a tile's spawn z (legged_gym)


@wp.struct
class TerrainParams:
    """The scalar part of TerrainCfg that the kernels need (see config.TerrainCfg for meanings)."""

    hs: float
    vs: float
    border_samples: int
    spx: int
    spy: int
    num_rows: int
    num_cols: int
    tile_length: float
    tile_width: float
    seed: int
    platform_size: float
    stones_platform_size: float
    pit_platform_size: float
    slope_max: float
    rough_cells: int
    step_height_min: float
    step_height_gain: float
    step_width: float
    obstacle_height_min: float
    obstacle_height_gain: float
    num_obstacles: int
    stones_size_scale: float
    stones_gap_easy: float
    stones_gap: float
    void_depth: float
    gap_size_gain: float
    pit_depth_gain: float
    fractal_octaves: int
    fractal_lacunarity: float
    fractal_gain: float
    fractal_frequency: float
    fractal_amplitude_min: float
    fractal_amplitude_gain: float
    wave_num_waves: int
    wave_amplitude_min: float
    wave_amplitude_gain: float


@wp.func
def quantize(h: float, vs: float) -> float:
    """Round a height to the nearest multiple of the vertical scale (halves round up)."""
    return wp.floor(h / vs + 0.5) * vs


@wp.func
def edge_distance(k: int, l: int, p: TerrainParams) -> float:
    """Chebyshev distance [m] from sample (k, l) to its tile's boundary (0 on the first row)."""
    ek = wp.min(k, p.spx - k)
    el = wp.min(l, p.spy - l)
    return float(wp.min(ek, el)) * p.hs


@wp.func
def centre_distance(k: int, l: int, p: TerrainParams) -> float:
    """Chebyshev distance [m] from sample (k, l) to its tile's centre."""
    dk = wp.abs(float(2 * k - p.spx)) * 0.5
    dl = wp.abs(float(2 * l - p.spy)) * 0.5
    return wp.max(dk, dl) * p.hs


@wp.func
def pyramid_height(k: int, l: int, slope: float, p: TerrainParams) -> float:
    """Square pyramid rising from 0 at the tile edge with `slope`, flat on the central platform."""
    e_max = (wp.min(p.tile_length, p.tile_width) - p.platform_size) * 0.5
    return slope * wp.min(edge_distance(k, l, p), e_max)


@wp.func
def rough_noise_steps(gi: int, gj: int, lattice: wp.array2d(dtype=float), p: TerrainParams) -> float:
    """Rough-slope noise at map sample (gi, gj), in whole vertical steps.

    The lattice holds integer step counts every `rough_cells` samples; bilinear interpolation with
    the exact fractions k / rough_cells, then rounding, gives the same integer on every device.
    """
    x0 = gi // p.rough_cells
    y0 = gj // p.rough_cells
    tx = float(gi - x0 * p.rough_cells) / float(p.rough_cells)
    ty = float(gj - y0 * p.rough_cells) / float(p.rough_cells)
    a = lattice[x0, y0] * (1.0 - tx) + lattice[x0 + 1, y0] * tx
    b = lattice[x0, y0 + 1] * (1.0 - tx) + lattice[x0 + 1, y0 + 1] * tx
    return wp.floor(a * (1.0 - ty) + b * ty + 0.5)


@wp.func
def stairs_height(k: int, l: int, d: float, p: TerrainParams) -> float:
    """Concentric square steps of width step_width, rising towards the platform (sign applied by caller)."""
    step = quantize(p.step_height_min + p.step_height_gain * d, p.vs)
    n_max = wp.floor((wp.min(p.tile_length, p.tile_width) - p.platform_size) / (2.0 * p.step_width))
    # the small epsilon makes exact multiples of the step width land on the upper step on every device
    n = wp.min(wp.floor(edge_distance(k, l, p) / p.step_width + 1.0e-4), n_max)
    return step * n


@wp.func
def discrete_height(
    r: int, c: int, k: int, l: int, d: float, rects: wp.array3d(dtype=wp.vec4), signs: wp.array3d(dtype=float),
    p: TerrainParams,
) -> float:
    """Obstacle rectangles (later ones overwrite earlier ones) of height +-h, with a flat platform."""
    if centre_distance(k, l, p) < 0.5 * p.platform_size:
        return 0.0
    h = quantize(p.obstacle_height_min + p.obstacle_height_gain * d, p.vs)
    u = float(k) * p.hs
    v = float(l) * p.hs
    out = float(0.0)
    for o in range(p.num_obstacles):
        rect = rects[r, c, o]
        if u >= rect[0] and u < rect[2] and v >= rect[1] and v < rect[3]:
            out = signs[r, c, o] * h
    return out


@wp.func
def stones_height(k: int, l: int, d: float, p: TerrainParams) -> float:
    """A square grid of stones (size s, gap g) over a pit of depth void_depth, flat platform in the centre."""
    if centre_distance(k, l, p) < 0.5 * p.stones_platform_size:
        return 0.0
    s = p.stones_size_scale * (1.05 - d)
    g = p.stones_gap
    if d == 0.0:
        g = p.stones_gap_easy
    pitch = s + g
    u = float(k) * p.hs
    v = float(l) * p.hs
    # the 1e-4 margins decide samples that sit exactly on a stone edge the same way on every device
    mu = u - wp.floor(u / pitch + 1.0e-4) * pitch
    mv = v - wp.floor(v / pitch + 1.0e-4) * pitch
    if mu < s - 1.0e-4 and mv < s - 1.0e-4:
        return 0.0
    return -p.void_depth


@wp.func
def fractal_height(x: float, y: float, d: float, p: TerrainParams) -> float:
    """Fractional Brownian motion of Perlin noise in world coordinates, peak amplitude rising with d."""
    total = float(0.0)
    norm = float(0.0)
    weight = float(1.0)
    freq = p.fractal_frequency
    for o in range(p.fractal_octaves):
        state = wp.rand_init(p.seed, o)
        total += weight * wp.noise(state, wp.vec2(x * freq, y * freq))
        norm += weight
        weight *= p.fractal_gain
        freq *= p.fractal_lacunarity
    amplitude = p.fractal_amplitude_min + p.fractal_amplitude_gain * d
    return amplitude * total / norm


@wp.func
def sub_terrain_height(
    kind: int, r: int, c: int, k: int, l: int, gi: int, gj: int, d: float,
    lattice: wp.array2d(dtype=float), rects: wp.array3d(dtype=wp.vec4), signs: wp.array3d(dtype=float),
    p: TerrainParams,
) -> float:
    """Unquantised height [m] of tile sample (k, l) of a tile of type `kind` and difficulty d."""
    if kind == SLOPE_UP:
        return -pyramid_height(k, l, p.slope_max * d, p)
    if kind == SLOPE_DOWN:
        return pyramid_height(k, l, p.slope_max * d, p)
    if kind == ROUGH_SLOPE:
        slope = quantize(pyramid_height(k, l, p.slope_max * d, p), p.vs)
        return slope + rough_noise_steps(gi, gj, lattice, p) * p.vs
    if kind == STAIRS_UP:
        return -stairs_height(k, l, d, p)
    if kind == STAIRS_DOWN:
        return stairs_height(k, l, d, p)
    if kind == DISCRETE:
        return discrete_height(r, c, k, l, d, rects, signs, p)
    if kind == STEPPING_STONES:
        return stones_height(k, l, d, p)
    if kind == GAP:
        b = centre_distance(k, l, p)
        half = 0.5 * p.platform_size
        if b >= half and b < half + p.gap_size_gain * d:
            return -p.void_depth
        return 0.0
    if kind == PIT:
        if centre_distance(k, l, p) < 0.5 * p.pit_platform_size:
            return -p.pit_depth_gain * d
        return 0.0
    if kind == FRACTAL:
        x = float(gi - p.border_samples) * p.hs
        y = float(gj - p.border_samples) * p.hs
        return fractal_height(x, y, d, p)
    if kind == WAVE:
        amplitude = p.wave_amplitude_min + p.wave_amplitude_gain * d
        n = float(p.wave_num_waves)
        su = wp.sin(2.0 * wp.pi * n * float(k) / float(p.spx))
        sv = wp.sin(2.0 * wp.pi * n * float(l) / float(p.spy))
        return 0.5 * amplitude * (su + sv)
    return 0.0


@wp.kernel
def generate_heights_kernel(
    tile_type: wp.array2d(dtype=wp.int32),
    tile_difficulty: wp.array2d(dtype=float),
    lattice: wp.array2d(dtype=float),
    rects: wp.array3d(dtype=wp.vec4),
    signs: wp.array3d(dtype=float),
    p: TerrainParams,
    heights: wp.array2d(dtype=float),
):
    """heights[i, j]: one thread per map sample; the border is flat at 0."""
    gi, gj = wp.tid()
    xi = gi - p.border_samples
    yj = gj - p.border_samples
    if xi < 0 or yj < 0 or xi >= p.num_rows * p.spx or yj >= p.num_cols * p.spy:
        heights[gi, gj] = 0.0
        return
    r = xi // p.spx
    c = yj // p.spy
    k = xi - r * p.spx
    l = yj - c * p.spy
    h = sub_terrain_height(tile_type[r, c], r, c, k, l, gi, gj, tile_difficulty[r, c], lattice, rects, signs, p)
    heights[gi, gj] = quantize(h, p.vs)


@wp.kernel
def tile_origin_kernel(
    heights: wp.array2d(dtype=float),
    p: TerrainParams,
    half_window: int,
    origins: wp.array2d(dtype=wp.vec3),
):
    """origins[r, c]: tile centre in the world, z = max height over the central window (one thread per tile)."""
    r, c = wp.tid()
    ci = p.border_samples + r * p.spx + p.spx // 2
    cj = p.border_samples + c * p.spy + p.spy // 2
    z = float(-1.0e30)
    for a in range(ci - half_window, ci + half_window):
        for b in range(cj - half_window, cj + half_window):
            z = wp.max(z, heights[a, b])
    origins[r, c] = wp.vec3((float(r) + 0.5) * p.tile_length, (float(c) + 0.5) * p.tile_width, z)
