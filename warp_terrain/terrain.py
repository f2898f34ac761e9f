"""`Terrain`: the generated heightfield on the device plus per-tile metadata.

World frame as legged_gym: sample (i, j) sits at x = i * hs - border, y = j * hs - border; rows
(difficulty levels) advance along x, columns (types) along y; tile (r, c) has its centre at
x = (r + 0.5) * tile_length, y = (c + 0.5) * tile_width.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from . import generate
from .config import TYPE_ID, TerrainCfg, column_types


def make_params(cfg: TerrainCfg) -> generate.TerrainParams:
    """Copy the scalar config into the kernels' struct."""
    p = generate.TerrainParams()
    p.hs = cfg.horizontal_scale
    p.vs = cfg.vertical_scale
    p.border_samples = cfg.border_samples
    p.spx = cfg.samples_per_tile_x
    p.spy = cfg.samples_per_tile_y
    p.num_rows = cfg.num_rows
    p.num_cols = cfg.num_cols
    p.tile_length = cfg.tile_length
    p.tile_width = cfg.tile_width
    p.seed = int(cfg.seed) & 0x7FFFFFFF
    p.platform_size = cfg.platform_size
    p.stones_platform_size = cfg.stones_platform_size
    p.pit_platform_size = cfg.pit_platform_size
    p.slope_max = cfg.slope_max
    p.rough_cells = rough_cells(cfg)
    p.step_height_min = cfg.step_height_min
    p.step_height_gain = cfg.step_height_gain
    p.step_width = cfg.step_width
    p.obstacle_height_min = cfg.obstacle_height_min
    p.obstacle_height_gain = cfg.obstacle_height_gain
    p.num_obstacles = cfg.num_obstacles
    p.stones_size_scale = cfg.stones_size_scale
    p.stones_gap_easy = cfg.stones_gap_easy
    p.stones_gap = cfg.stones_gap
    p.void_depth = cfg.void_depth
    p.gap_size_gain = cfg.gap_size_gain
    p.pit_depth_gain = cfg.pit_depth_gain
    p.fractal_octaves = cfg.fractal_octaves
    p.fractal_lacunarity = cfg.fractal_lacunarity
    p.fractal_gain = cfg.fractal_gain
    p.fractal_frequency = cfg.fractal_frequency
    p.fractal_amplitude_min = cfg.fractal_amplitude_min
    p.fractal_amplitude_gain = cfg.fractal_amplitude_gain
    p.wave_num_waves = cfg.wave_num_waves
    p.wave_amplitude_min = cfg.wave_amplitude_min
    p.wave_amplitude_gain = cfg.wave_amplitude_gain
    return p


def rough_cells(cfg: TerrainCfg) -> int:
    """Samples per rough-noise lattice cell: the downsample length rounded to whole samples."""
    return max(1, int(round(cfg.rough_noise_downsample / cfg.horizontal_scale)))


def draw_tile_parameters(cfg: TerrainCfg, nx: int, ny: int) -> dict[str, np.ndarray]:
    """Host-side random per-tile quantities, drawn once from NumPy's Generator seeded by cfg.seed.

    Returns tile_type (rows, cols) int32, tile_difficulty (rows, cols) float32, rects
    (rows, cols, n, 4) float32 [u0, v0, u1, v1] in tile-local metres, signs (rows, cols, n)
    float32 (+1 / -1), lattice (lx, ly) float32 rough-slope noise in whole vertical steps
    (multiples of rough_noise_step, expressed in vertical_scale units) every `rough_cells` samples.
    """
    rows, cols = cfg.num_rows, cfg.num_cols
    streams = [np.random.default_rng(s) for s in np.random.SeedSequence(int(cfg.seed)).spawn(3)]
    rng_difficulty, rng_rects, rng_noise = streams

    type_ids = np.array([TYPE_ID[name] for name in column_types(cfg)], dtype=np.int32)
    tile_type = np.broadcast_to(type_ids[None, :], (rows, cols)).copy()
    if cfg.curriculum:
        difficulty = np.broadcast_to((np.arange(rows, dtype=np.float32) / rows)[:, None], (rows, cols)).copy()
    else:
        difficulty = rng_difficulty.choice(np.asarray(cfg.random_difficulties, dtype=np.float32), size=(rows, cols))

    n = max(cfg.num_obstacles, 1)  # keep the array non-empty; the kernel loops num_obstacles times
    sizes = rng_rects.uniform(cfg.obstacle_min_size, cfg.obstacle_max_size, size=(rows, cols, n, 2))
    starts = rng_rects.uniform(0.0, 1.0, size=(rows, cols, n, 2))
    starts[..., 0] *= cfg.tile_length - sizes[..., 0]
    starts[..., 1] *= cfg.tile_width - sizes[..., 1]
    rects = np.concatenate([starts, starts + sizes], axis=-1).astype(np.float32)
    signs = rng_rects.choice(np.array([-1.0, 1.0], dtype=np.float32), size=(rows, cols, n))

    cells = rough_cells(cfg)
    lx, ly = (nx - 1) // cells + 2, (ny - 1) // cells + 2
    levels = int(round(cfg.rough_noise_range / cfg.rough_noise_step))
    steps_per_level = max(1, int(round(cfg.rough_noise_step / cfg.vertical_scale)))
    lattice = (rng_noise.integers(-levels, levels + 1, size=(lx, ly)) * steps_per_level).astype(np.float32)
    return {
        "tile_type": tile_type,
        "tile_difficulty": difficulty.astype(np.float32),
        "rects": rects,
        "signs": signs.astype(np.float32),
        "lattice": lattice,
    }


class Terrain:
    """A generated terrain map (or a plane) on one Warp device.

    Attributes:
        heights: wp.array2d float32 (nx, ny) [m] on the device.
        heights_torch: zero-copy torch view of `heights`.
        tile_origins: torch float32 (num_rows, num_cols, 3): tile centres, z = max height in the
            central 2 m x 2 m (legged_gym spawn rule).
        tile_types: type name of each column.
        tile_type_ids, tile_difficulty: numpy (num_rows, num_cols) per-tile type id and difficulty.

    With mesh_type == "plane" the map is a 2 x 2 array of zeros (so sampling returns 0 anywhere,
    by clamping) and tile origins still sit at tile centres with z = 0; `TerrainCurriculum` then
    ignores them and lays env origins on a grid with spacing cfg.env_spacing (legged_gym).
    """

    def __init__(self, cfg: TerrainCfg | None = None, device: str | wp.context.Device | None = None):
        self.cfg = cfg if cfg is not None else TerrainCfg()
        self.cfg.validate()
        self.device = wp.get_device(device)
        self.torch_device = wp.device_to_torch(self.device)
        cfg = self.cfg
        self.mesh_type = cfg.mesh_type
        self.num_rows, self.num_cols = cfg.num_rows, cfg.num_cols
        self.tile_length, self.tile_width = cfg.tile_length, cfg.tile_width
        self.horizontal_scale, self.vertical_scale = cfg.horizontal_scale, cfg.vertical_scale
        self.tile_types = column_types(cfg)
        self.is_plane = cfg.mesh_type == "plane"

        if self.is_plane:
            self.border = 0.0
            self.nx = self.ny = 2
        else:
            self.border = cfg.border_samples * cfg.horizontal_scale
            self.nx = cfg.num_rows * cfg.samples_per_tile_x + 2 * cfg.border_samples
            self.ny = cfg.num_cols * cfg.samples_per_tile_y + 2 * cfg.border_samples
        # nominal extent: the last sample sits at size - hs - border
        self.size_x = self.nx * cfg.horizontal_scale
        self.size_y = self.ny * cfg.horizontal_scale

        self.params = make_params(cfg)
        host = draw_tile_parameters(cfg, self.nx, self.ny)
        self.tile_type_ids = host["tile_type"]
        self.tile_difficulty = host["tile_difficulty"]
        self.heights = wp.zeros((self.nx, self.ny), dtype=wp.float32, device=self.device)
        origins = wp.zeros((cfg.num_rows, cfg.num_cols), dtype=wp.vec3, device=self.device)
        if self.is_plane:
            centres = np.zeros((cfg.num_rows, cfg.num_cols, 3), dtype=np.float32)
            centres[..., 0] = (np.arange(cfg.num_rows)[:, None] + 0.5) * cfg.tile_length
            centres[..., 1] = (np.arange(cfg.num_cols)[None, :] + 0.5) * cfg.tile_width
            origins = wp.array(centres, dtype=wp.vec3, device=self.device)
        else:
            self._generate(host, origins)
        self.heights_torch = wp.to_torch(self.heights)
        self.tile_origins = wp.to_torch(origins).reshape(cfg.num_rows, cfg.num_cols, 3)
        self._origins_wp = origins  # keeps the memory behind tile_origins alive

    def _generate(self, host: dict[str, np.ndarray], origins: wp.array) -> None:
        dev = self.device
        self._tile_type = wp.array(host["tile_type"], dtype=wp.int32, device=dev)
        self._tile_difficulty = wp.array(host["tile_difficulty"], dtype=wp.float32, device=dev)
        self._lattice = wp.array(host["lattice"], dtype=wp.float32, device=dev)
        self._rects = wp.array(host["rects"], dtype=wp.vec4, device=dev)
        self._signs = wp.array(host["signs"], dtype=wp.float32, device=dev)
        self.generate()
        half_window = int(round(0.5 * generate.ORIGIN_WINDOW / self.horizontal_scale))
        half_window = max(1, min(half_window, self.cfg.samples_per_tile_x // 2, self.cfg.samples_per_tile_y // 2))
        wp.launch(
            generate.tile_origin_kernel,
            dim=(self.num_rows, self.num_cols),
            inputs=[self.heights, self.params, half_window],
            outputs=[origins],
            device=dev,
        )

    def generate(self) -> None:
        """(Re)write `heights` from the stored per-tile parameters: one launch, one thread per sample."""
        if self.is_plane:
            return
        wp.launch(
            generate.generate_heights_kernel,
            dim=(self.nx, self.ny),
            inputs=[self._tile_type, self._tile_difficulty, self._lattice, self._rects, self._signs, self.params],
            outputs=[self.heights],
            device=self.device,
        )

    def sample_xy(self) -> tuple[np.ndarray, np.ndarray]:
        """World x (nx,) and y (ny,) of the samples."""
        hs = self.horizontal_scale
        return np.arange(self.nx) * hs - self.border, np.arange(self.ny) * hs - self.border

    def heights_numpy(self) -> np.ndarray:
        """Host copy of the heightfield (nx, ny)."""
        return self.heights.numpy()

    def tile_slice(self, row: int, col: int) -> tuple[slice, slice]:
        """Index slices of tile (row, col) in `heights`."""
        if not (0 <= row < self.num_rows and 0 <= col < self.num_cols):
            raise ValueError(f"tile (row={row}, col={col}) out of range ({self.num_rows} x {self.num_cols})")
        b, sx, sy = self.cfg.border_samples, self.cfg.samples_per_tile_x, self.cfg.samples_per_tile_y
        return slice(b + row * sx, b + (row + 1) * sx), slice(b + col * sy, b + (col + 1) * sy)

    def __repr__(self) -> str:
        return (
            f"Terrain({self.mesh_type}, {self.num_rows}x{self.num_cols} tiles of {self.tile_length}x{self.tile_width} m, "
            f"samples {self.nx}x{self.ny}, device={self.device})"
        )
