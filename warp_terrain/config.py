"""Terrain configuration: one dataclass, validated on construction.

Defaults follow legged_gym (`LeggedRobotCfg.terrain`): a 10 x 20 grid of 8 m x 8 m tiles,
0.1 m / 0.005 m horizontal / vertical scale and a 25 m flat border. Rows are difficulty levels,
columns are terrain types.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

# Sub-terrain type names; the index of a name is its integer type id inside the kernels.
# "up" / "down" are seen from a robot that spawns on the central platform and walks outwards:
# on "stairs_up" it climbs (the platform is the lowest point), on "stairs_down" it descends.
TERRAIN_TYPES: tuple[str, ...] = (
    "flat",
    "slope_up",
    "slope_down",
    "rough_slope",
    "stairs_up",
    "stairs_down",
    "discrete",
    "stepping_stones",
    "gap",
    "pit",
    "fractal",
    "wave",
)
TYPE_ID: dict[str, int] = {name: i for i, name in enumerate(TERRAIN_TYPES)}

MESH_TYPES: tuple[str, ...] = ("heightfield", "plane")


def _default_proportions() -> dict[str, float]:
    # legged_gym's default list [0.1, 0.1, 0.35, 0.25, 0.2]; its smooth-slope share is split
    # half down / half up, so with 20 columns this reproduces legged_gym's column layout.
    return {
        "slope_up": 0.05,
        "slope_down": 0.05,
        "rough_slope": 0.1,
        "stairs_up": 0.35,
        "stairs_down": 0.25,
        "discrete": 0.2,
    }


@dataclass
class TerrainCfg:
    """Everything that defines a terrain map. Lengths in metres, heights in metres.

    `proportions` maps type names (see `TERRAIN_TYPES`) to weights; they are normalised, and
    column j gets the first type whose cumulative share exceeds j / num_cols + 0.001 (legged_gym).
    With `curriculum` the difficulty of row r is r / num_rows; without it each tile draws its
    difficulty from `random_difficulties` (columns keep their types so `Terrain.tile_types`
    still names each column).
    """

    mesh_type: str = "heightfield"
    num_rows: int = 10
    num_cols: int = 20
    tile_length: float = 8.0  # along x (rows / levels advance along x)
    tile_width: float = 8.0  # along y (columns / types advance along y)
    horizontal_scale: float = 0.1
    vertical_scale: float = 0.005
    border: float = 25.0
    proportions: dict[str, float] = field(default_factory=_default_proportions)
    curriculum: bool = True
    random_difficulties: tuple[float, ...] = (0.5, 0.75, 0.9)
    seed: int = 0
    env_spacing: float = 3.0  # origin grid spacing when mesh_type == "plane"

    # Platforms: flat central squares (side length) where robots spawn.
    platform_size: float = 3.0  # slopes, stairs, discrete obstacles, gap
    stones_platform_size: float = 4.0
    pit_platform_size: float = 4.0  # side of the central pit (legged_gym: 4 m)

    # slopes: slope = slope_max * d (rise over run)
    slope_max: float = 0.4
    # rough slope: uniform noise in [-range, range] with `rough_noise_step` resolution, drawn on a
    # `rough_noise_downsample` grid (rounded to whole samples), bilinearly interpolated and rounded
    # to the vertical scale
    rough_noise_range: float = 0.05
    rough_noise_step: float = 0.005
    rough_noise_downsample: float = 0.2
    # stairs: height = step_height_min + step_height_gain * d
    step_height_min: float = 0.05
    step_height_gain: float = 0.18
    step_width: float = 0.31
    # discrete obstacles: height = min + gain * d, each rectangle +height or -height
    obstacle_height_min: float = 0.05
    obstacle_height_gain: float = 0.2
    num_obstacles: int = 20
    obstacle_min_size: float = 1.0
    obstacle_max_size: float = 2.0
    # stepping stones: size = stones_size_scale * (1.05 - d); gap 0.05 m at d = 0 else 0.1 m
    stones_size_scale: float = 1.5
    stones_gap_easy: float = 0.05
    stones_gap: float = 0.1
    void_depth: float = 2.0  # depth of the pit under stepping stones and of gaps (legged_gym: 10 m / 5 m)
    # gap: ring of width gap_size_gain * d around the platform
    gap_size_gain: float = 1.0
    # pit: depth pit_depth_gain * d
    pit_depth_gain: float = 1.0
    # fractal hills: fBm of Perlin noise, amplitude = min + gain * d (peak value of the sum)
    fractal_octaves: int = 4
    fractal_lacunarity: float = 2.0
    fractal_gain: float = 0.5
    fractal_frequency: float = 0.5  # cycles per metre of the first octave
    fractal_amplitude_min: float = 0.02
    fractal_amplitude_gain: float = 0.3
    # wave: h = A/2 (sin(2 pi n u / L) + sin(2 pi n v / W)), A = min + gain * d
    wave_num_waves: int = 2
    wave_amplitude_min: float = 0.05
    wave_amplitude_gain: float = 0.15

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raise ValueError naming the first bad field."""
        if self.mesh_type not in MESH_TYPES:
            raise ValueError(f"TerrainCfg.mesh_type must be one of {MESH_TYPES}, got {self.mesh_type!r}")
        for name in ("num_rows", "num_cols", "fractal_octaves", "wave_num_waves"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value <= 0:
                raise ValueError(f"TerrainCfg.{name} must be a positive integer, got {value!r}")
        if not isinstance(self.num_obstacles, int) or self.num_obstacles < 0:
            raise ValueError(f"TerrainCfg.num_obstacles must be a non-negative integer, got {self.num_obstacles!r}")
        positive = (
            "tile_length", "tile_width", "horizontal_scale", "vertical_scale", "env_spacing",
            "step_width", "obstacle_min_size", "obstacle_max_size", "stones_size_scale",
            "rough_noise_downsample", "rough_noise_step", "fractal_frequency", "fractal_lacunarity",
        )  # fmt: skip
        for name in positive:
            value = float(getattr(self, name))
            if not value > 0.0:
                raise ValueError(f"TerrainCfg.{name} must be > 0, got {value!r}")
        non_negative = (
            "border", "platform_size", "stones_platform_size", "pit_platform_size", "slope_max",
            "rough_noise_range", "step_height_min", "step_height_gain", "obstacle_height_min",
            "obstacle_height_gain", "stones_gap_easy", "stones_gap", "void_depth", "gap_size_gain",
            "pit_depth_gain", "fractal_gain", "fractal_amplitude_min", "fractal_amplitude_gain",
            "wave_amplitude_min", "wave_amplitude_gain",
        )  # fmt: skip
        for name in non_negative:
            value = float(getattr(self, name))
            if not value >= 0.0:
                raise ValueError(f"TerrainCfg.{name} must be >= 0, got {value!r}")
        if self.obstacle_max_size < self.obstacle_min_size:
            raise ValueError("TerrainCfg.obstacle_max_size must be >= obstacle_min_size")
        # sizes that must fit in a tile, checked only where a type that uses them is present
        used = {n for n, w in self.proportions.items() if isinstance(w, (int, float)) and w > 0} if isinstance(
            self.proportions, dict) else set()  # fmt: skip
        fits = {
            "obstacle_max_size": {"discrete"},
            "platform_size": {"slope_up", "slope_down", "rough_slope", "stairs_up", "stairs_down", "discrete", "gap"},
            "stones_platform_size": {"stepping_stones"},
            "pit_platform_size": {"pit"},
        }
        for name, users in fits.items():
            if used & users and getattr(self, name) > min(self.tile_length, self.tile_width):
                raise ValueError(f"TerrainCfg.{name} must fit in a tile (<= tile_length and tile_width)")
        if self.mesh_type == "heightfield":
            for name in ("tile_length", "tile_width"):
                cells = getattr(self, name) / self.horizontal_scale
                if abs(cells - round(cells)) > 1e-4 or round(cells) < 2:
                    raise ValueError(
                        f"TerrainCfg.{name} must be a multiple (>= 2x) of horizontal_scale, "
                        f"got {getattr(self, name)} and {self.horizontal_scale}"
                    )
        if not isinstance(self.proportions, dict) or not self.proportions:
            raise ValueError("TerrainCfg.proportions must be a non-empty dict of type name -> weight")
        for name, weight in self.proportions.items():
            if name not in TYPE_ID:
                raise ValueError(f"TerrainCfg.proportions: unknown terrain type {name!r}; known: {TERRAIN_TYPES}")
            if not float(weight) >= 0.0:
                raise ValueError(f"TerrainCfg.proportions[{name!r}] must be >= 0, got {weight!r}")
        if sum(float(w) for w in self.proportions.values()) <= 0.0:
            raise ValueError("TerrainCfg.proportions: all proportions are zero")
        if not self.curriculum:
            if not self.random_difficulties:
                raise ValueError("TerrainCfg.random_difficulties must be non-empty when curriculum is off")
            for d in self.random_difficulties:
                if not 0.0 <= float(d) < 1.0:
                    raise ValueError(f"TerrainCfg.random_difficulties values must lie in [0, 1), got {d!r}")

    def replace(self, **changes) -> TerrainCfg:
        """A validated copy with some fields changed."""
        return dataclasses.replace(self, **changes)

    @property
    def samples_per_tile_x(self) -> int:
        return int(round(self.tile_length / self.horizontal_scale))

    @property
    def samples_per_tile_y(self) -> int:
        return int(round(self.tile_width / self.horizontal_scale))

    @property
    def border_samples(self) -> int:
        return int(round(self.border / self.horizontal_scale))


def column_types(cfg: TerrainCfg) -> list[str]:
    """Type name of each column: legged_gym's `choice = j / num_cols + 0.001` over cumulative proportions."""
    names = [n for n in TERRAIN_TYPES if float(cfg.proportions.get(n, 0.0)) > 0.0]
    weights = [float(cfg.proportions[n]) for n in names]
    total = sum(weights)
    cumulative, acc = [], 0.0
    for w in weights:
        acc += w / total
        cumulative.append(acc)
    types = []
    for j in range(cfg.num_cols):
        choice = j / cfg.num_cols + 0.001
        k = next((i for i, c in enumerate(cumulative) if choice < c), len(names) - 1)
        types.append(names[k])
    return types


def _parse_value(name: str, text: str, current):
    if isinstance(current, bool):
        if text.lower() in ("1", "true", "yes", "on"):
            return True
        if text.lower() in ("0", "false", "no", "off"):
            return False
        raise ValueError(f"TerrainCfg.{name}: expected a boolean, got {text!r}")
    if isinstance(current, int):
        return int(text)
    if isinstance(current, float):
        return float(text)
    if isinstance(current, tuple):
        return tuple(float(v) for v in text.split(",") if v)
    if isinstance(current, dict):  # proportions=stairs_up:0.5,fractal:0.5
        out = {}
        for item in text.split(","):
            if not item:
                continue
            key, sep, weight = item.partition(":")
            out[key] = float(weight) if sep else 1.0
        return out
    return text


def cfg_from_overrides(items: list[str], base: TerrainCfg | None = None, extras: tuple[str, ...] = ()):
    """Build a TerrainCfg from `key=value` strings (e.g. from a command line).

    Keys in `extras` (e.g. "device") are returned separately as strings; any other key must be a
    TerrainCfg field. Returns (cfg, extra_values).
    """
    base = base if base is not None else TerrainCfg()
    names = {f.name for f in dataclasses.fields(TerrainCfg)}
    changes, extra_values = {}, {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep:
            raise ValueError(f"expected key=value, got {item!r}")
        if key in extras:
            extra_values[key] = text
        elif key in names:
            changes[key] = _parse_value(key, text, getattr(base, key))
        else:
            raise ValueError(f"unknown option {key!r}; TerrainCfg fields: {sorted(names)}; others: {list(extras)}")
    return dataclasses.replace(base, **changes), extra_values
