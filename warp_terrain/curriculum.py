"""Terrain curriculum: per-env (level, type) and env origins on the device (legged_gym's rule).

All state is torch tensors on the terrain's device; `update` uses only device ops (indexing,
torch.where, torch.randint with a device generator), so it never synchronises with the host.
"""

from __future__ import annotations

import math

import torch

from .terrain import Terrain


def plane_env_origins(num_envs: int, spacing: float, device: torch.device) -> torch.Tensor:
    """legged_gym's origin grid for a plane: floor(sqrt(N)) columns, `spacing` metres apart, z = 0."""
    num_cols = max(1, int(math.floor(math.sqrt(num_envs))))
    num_rows = int(math.ceil(num_envs / num_cols))
    xx, yy = torch.meshgrid(torch.arange(num_rows), torch.arange(num_cols), indexing="ij")
    origins = torch.zeros((num_envs, 3), dtype=torch.float32)
    origins[:, 0] = spacing * xx.flatten()[:num_envs]
    origins[:, 1] = spacing * yy.flatten()[:num_envs]
    return origins.to(device)


class TerrainCurriculum:
    """Levels (rows) and types (columns) of each env, and the env origins they imply.

    curriculum=True (legged_gym): initial level uniform in [0, max_init_level]; after an episode an
    env moves up one level if it walked farther than half a tile (tile_length / 2), down one if it
    walked less than half its commanded distance (and did not move up); levels below 0 clip to 0, an
    env that passes the top level is sent to a uniformly random level.
    curriculum=False (random-level mode): every update draws a uniformly random level in
    [0, num_rows) for the updated envs (legged_gym instead keeps the initial random level).
    Types are assigned evenly by env index: type = floor(i * num_cols / N).
    On a plane terrain the levels and types stay 0 and the origins form a grid of
    terrain.cfg.env_spacing (legged_gym); `update` leaves them unchanged. `hold(level)` puts every env on
    one level and keeps it there (replays and evaluations at one difficulty).
    """

    def __init__(
        self,
        terrain: Terrain,
        num_envs: int,
        device: str | torch.device | None = None,
        curriculum: bool = True,
        max_init_level: int = 5,
        seed: int = 0,
    ):
        if num_envs <= 0:
            raise ValueError(f"TerrainCurriculum.num_envs must be > 0, got {num_envs}")
        self.terrain = terrain
        self.num_envs = int(num_envs)
        self.device = torch.device(terrain.torch_device if device is None else device)
        self.curriculum = bool(curriculum)
        self.held = False  # set by hold(): updates leave the levels as they are
        self.is_plane = terrain.is_plane
        self.num_levels = terrain.num_rows
        self.num_types = terrain.num_cols
        self.half_tile = 0.5 * terrain.tile_length
        if not self.is_plane and not (0 <= int(max_init_level) <= self.num_levels - 1):
            raise ValueError(
                f"TerrainCurriculum.max_init_level must lie in [0, num_rows - 1 = {self.num_levels - 1}], "
                f"got {max_init_level}"
            )
        self.max_init_level = int(max_init_level)
        self.generator = torch.Generator(device=self.device)
        self.generator.manual_seed(int(seed))
        self.tile_origins = terrain.tile_origins.to(self.device)

        n = self.num_envs
        if self.is_plane:
            self.levels = torch.zeros(n, dtype=torch.int64, device=self.device)
            self.types = torch.zeros(n, dtype=torch.int64, device=self.device)
            self.env_origins = plane_env_origins(n, terrain.cfg.env_spacing, self.device)
            return
        top = self.max_init_level if self.curriculum else self.num_levels - 1
        self.levels = torch.randint(0, top + 1, (n,), generator=self.generator, device=self.device)
        self.types = (torch.arange(n, device=self.device) * self.num_types) // n
        self.env_origins = self.tile_origins[self.levels, self.types].clone()

    def update(self, env_ids: torch.Tensor, distance: torch.Tensor, command_distance: torch.Tensor) -> None:
        """Apply the level rule to `env_ids` and rewrite their rows of env_origins in place.

        distance: (len(env_ids),) distance walked from the origin in the episode [m] (legged_gym:
        |base_xy - origin_xy|); command_distance: (len(env_ids),) distance the command asked for
        (legged_gym: |cmd_xy| * episode_length_s). Call it on reset, not on the very first reset.
        """
        if self.is_plane or self.held or env_ids.numel() == 0:
            return
        ids = env_ids.to(device=self.device, dtype=torch.int64)
        if self.curriculum:
            distance = distance.to(self.device)
            command_distance = command_distance.to(self.device)
            up = distance > self.half_tile
            down = (distance < 0.5 * command_distance) & ~up
            level = self.levels[ids] + up.to(torch.int64) - down.to(torch.int64)
            wrapped = torch.randint(0, self.num_levels, level.shape, generator=self.generator, device=self.device)
            level = torch.where(level >= self.num_levels, wrapped, level.clamp(min=0))
        else:
            level = torch.randint(0, self.num_levels, ids.shape, generator=self.generator, device=self.device)
        self.levels[ids] = level
        self.env_origins[ids] = self.tile_origins[level, self.types[ids]]

    def hold(self, level: int) -> None:
        """Every env on `level` (origins rewritten in place), kept there by every later update."""
        top = 0 if self.is_plane else self.num_levels - 1
        if not isinstance(level, int) or not 0 <= level <= top:
            raise ValueError(f"terrain level must be an int in [0, {top}], got {level!r}")
        self.levels.fill_(level)
        if not self.is_plane:
            self.env_origins.copy_(self.tile_origins[self.levels, self.types])
        self.held = True

    def state_dict(self) -> dict:
        """Levels and the random stream, for a checkpoint: a resumed run goes on from the levels its robots
        reached instead of drawing initial levels again (types and origins follow from the levels)."""
        return {"levels": self.levels.detach().cpu().clone(), "generator": self.generator.get_state()}

    def load_state_dict(self, state: dict) -> None:
        """Restore `state_dict()`; env_origins are rewritten in place (views of it stay valid)."""
        levels = torch.as_tensor(state["levels"], dtype=torch.int64)
        if levels.shape != (self.num_envs,):
            raise ValueError(f"TerrainCurriculum state holds levels of shape {tuple(levels.shape)}, this "
                             f"curriculum has {self.num_envs} envs")
        top = 0 if self.is_plane else self.num_levels - 1
        if not (0 <= int(levels.min()) and int(levels.max()) <= top):
            raise ValueError(f"TerrainCurriculum state holds levels outside [0, {top}]: "
                             f"[{int(levels.min())}, {int(levels.max())}]")
        self.levels.copy_(levels.to(self.device))
        if not self.is_plane:
            self.env_origins.copy_(self.tile_origins[self.levels, self.types])
        # a checkpoint loaded with map_location="cuda" brings it as a CUDA tensor; set_state takes a CPU one
        self.generator.set_state(state["generator"].cpu())

    def mean_level(self) -> torch.Tensor:
        """Mean terrain level over all envs, a 0-dim float tensor on the device (no host sync)."""
        return self.levels.to(torch.float32).mean()
