"""Terrain curriculum: legged_gym's level rule on constructed distances and commands."""

from __future__ import annotations

import pytest
import torch
import warp as wp

from warp_terrain import Terrain, TerrainCfg, TerrainCurriculum

wp.config.quiet = True


@pytest.fixture(scope="module")
def terrain() -> Terrain:
    cfg = TerrainCfg(num_rows=6, num_cols=4, tile_length=4.0, tile_width=4.0, border=0.5, platform_size=1.0,
                     proportions={"stairs_up": 1.0, "pit": 1.0}, pit_platform_size=3.0)  # fmt: skip
    return Terrain(cfg, device="cpu")


def reference_update(levels, ids, distance, command_distance, half_tile, num_rows):
    """The rule written plainly, one env at a time (wrapping marked by -1: random)."""
    out = levels.clone()
    for i, env in enumerate(ids.tolist()):
        up = distance[i] > half_tile
        down = (distance[i] < 0.5 * command_distance[i]) and not up
        level = int(levels[env]) + int(up) - int(down)
        out[env] = -1 if level >= num_rows else max(level, 0)
    return out


def test_initial_levels_types_and_origins(terrain):
    n = 40
    cur = TerrainCurriculum(terrain, n, "cpu", curriculum=True, max_init_level=3, seed=1)
    assert cur.levels.dtype == torch.int64 and cur.types.dtype == torch.int64
    assert cur.levels.min() >= 0 and cur.levels.max() <= 3 and len(set(cur.levels.tolist())) > 1
    assert cur.types.tolist() == [i * 4 // n for i in range(n)]  # evenly by env index
    assert torch.equal(cur.env_origins, terrain.tile_origins[cur.levels, cur.types])
    assert cur.env_origins.shape == (n, 3) and cur.env_origins.dtype == torch.float32
    same = TerrainCurriculum(terrain, n, "cpu", curriculum=True, max_init_level=3, seed=1)
    assert torch.equal(same.levels, cur.levels)


def test_update_rule(terrain):
    n = 8
    cur = TerrainCurriculum(terrain, n, "cpu", max_init_level=0)
    cur.levels[:] = torch.tensor([0, 0, 2, 2, 5, 5, 3, 1])
    before_origins = cur.env_origins.clone()
    ids = torch.tensor([0, 1, 2, 3, 4, 6, 7])
    #                         down/clip up   down  stay  up->wrap  stay(up wins)  down
    distance = torch.tensor([0.5, 2.5, 0.5, 1.5, 2.1, 3.0, 0.2])
    command = torch.tensor([4.0, 0.0, 4.0, 2.0, 0.0, 9.0, 1.0])
    expected = reference_update(cur.levels, ids, distance, command, 2.0, 6)
    cur.update(ids, distance, command)
    got = cur.levels
    assert got.tolist()[:4] == [0, 1, 1, 2] and got[6] == 4 and got[7] == 0 and got[5] == 5
    assert 0 <= got[4] < 6  # solved the top level: sent to a random level
    keep = expected >= 0
    assert torch.equal(got[keep], expected[keep])
    assert torch.equal(cur.env_origins[ids], terrain.tile_origins[got[ids], cur.types[ids]])
    assert torch.equal(cur.env_origins[5], before_origins[5])  # untouched env
    # in place: same tensor object
    origins = cur.env_origins
    cur.update(torch.tensor([1]), torch.tensor([3.0]), torch.tensor([1.0]))
    assert cur.env_origins is origins and cur.levels[1] == 2


def test_wrap_draws_all_levels(terrain):
    n = 200
    cur = TerrainCurriculum(terrain, n, "cpu", max_init_level=5, seed=3)
    cur.levels[:] = 5
    cur.update(torch.arange(n), torch.full((n,), 10.0), torch.zeros(n))
    assert set(cur.levels.tolist()) == set(range(6))


def test_random_level_mode(terrain):
    n = 300
    cur = TerrainCurriculum(terrain, n, "cpu", curriculum=False, seed=0)
    assert set(cur.levels.tolist()) == set(range(6))  # initial levels over all rows
    first = cur.levels.clone()
    ids = torch.arange(0, n, 2)
    cur.update(ids, torch.zeros(len(ids)), torch.full((len(ids),), 100.0))  # would move down under the curriculum
    assert torch.equal(cur.levels[1::2], first[1::2])
    assert set(cur.levels[ids].tolist()) == set(range(6)) and not torch.equal(cur.levels[ids], first[ids])
    assert torch.equal(cur.env_origins, terrain.tile_origins[cur.levels, cur.types])


def test_mean_level_is_a_device_scalar(terrain):
    cur = TerrainCurriculum(terrain, 4, "cpu", max_init_level=0)
    cur.levels[:] = torch.tensor([0, 1, 2, 5])
    m = cur.mean_level()
    assert isinstance(m, torch.Tensor) and m.dim() == 0 and m.item() == pytest.approx(2.0)


def test_level_out_of_range(terrain):
    with pytest.raises(ValueError, match="max_init_level"):
        TerrainCurriculum(terrain, 4, "cpu", max_init_level=6)
    with pytest.raises(ValueError, match="max_init_level"):
        TerrainCurriculum(terrain, 4, "cpu", max_init_level=-1)
    with pytest.raises(ValueError, match="num_envs"):
        TerrainCurriculum(terrain, 0, "cpu")


def test_plane_origins_grid():
    terrain = Terrain(TerrainCfg(mesh_type="plane", env_spacing=3.0), device="cpu")
    cur = TerrainCurriculum(terrain, 10, "cpu")
    # legged_gym: floor(sqrt(10)) = 3 columns, 4 rows, 3 m apart
    expected = [[3.0 * (i // 3), 3.0 * (i % 3), 0.0] for i in range(10)]
    assert cur.env_origins.tolist() == expected
    cur.update(torch.arange(10), torch.full((10,), 9.0), torch.zeros(10))
    assert cur.env_origins.tolist() == expected and cur.mean_level().item() == 0.0


@pytest.mark.skipif(not torch.cuda.is_available(), reason="CUDA not available")
def test_update_on_cuda_stays_on_device(terrain):
    gpu = Terrain(terrain.cfg, device="cuda:0")
    cur = TerrainCurriculum(gpu, 64, "cuda:0")
    ids = torch.arange(0, 64, 3, device="cuda:0")
    cur.update(ids, torch.full((len(ids),), 3.0, device="cuda:0"), torch.zeros(len(ids), device="cuda:0"))
    assert cur.levels.is_cuda and cur.env_origins.is_cuda and cur.mean_level().is_cuda


def test_state_round_trip_restores_levels_origins_and_random_stream(terrain):
    run = TerrainCurriculum(terrain, 16, max_init_level=3, seed=1)
    ids = torch.arange(16)
    run.update(ids, torch.full((16,), 3.0), torch.zeros(16))  # everyone walked a whole tile: up one level
    state = run.state_dict()
    resumed = TerrainCurriculum(terrain, 16, max_init_level=3, seed=2)  # a different initial draw
    origins_view = resumed.env_origins
    resumed.load_state_dict(state)
    assert torch.equal(resumed.levels, run.levels)
    assert torch.equal(resumed.env_origins, run.env_origins) and resumed.env_origins is origins_view
    # the same random stream from here on: envs past the top level are sent to the same random levels
    top = torch.full((16,), 10.0)
    run.levels.fill_(terrain.num_rows - 1)
    resumed.levels.fill_(terrain.num_rows - 1)
    run.update(ids, top, torch.zeros(16))
    resumed.update(ids, top, torch.zeros(16))
    assert torch.equal(resumed.levels, run.levels)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="CUDA not available")
def test_state_loaded_onto_cuda_is_accepted(terrain):
    """A checkpoint loaded with map_location="cuda" brings the generator state as a CUDA tensor, which
    torch.Generator.set_state refuses (the resumes of 2026-12-14 on the GPU failed that way)."""
    gpu = Terrain(terrain.cfg, device="cuda:0")
    run = TerrainCurriculum(gpu, 16, "cuda:0", max_init_level=3, seed=1)
    state = {key: value.to("cuda:0") for key, value in run.state_dict().items()}
    resumed = TerrainCurriculum(gpu, 16, "cuda:0", max_init_level=3, seed=2)
    resumed.load_state_dict(state)
    assert torch.equal(resumed.levels, run.levels)


def test_hold_keeps_every_env_on_one_level(terrain):
    cur = TerrainCurriculum(terrain, 12, max_init_level=3, seed=5)
    origins_view = cur.env_origins
    cur.hold(4)
    assert cur.levels.tolist() == [4] * 12 and cur.env_origins is origins_view
    torch.testing.assert_close(cur.env_origins, cur.tile_origins[cur.levels, cur.types])
    ids = torch.arange(12)
    cur.update(ids, torch.full((12,), 10.0), torch.zeros(12))  # would move every env up a level
    cur.update(ids, torch.zeros(12), torch.full((12,), 10.0))  # and down
    assert cur.levels.tolist() == [4] * 12
    with pytest.raises(ValueError, match="terrain level must be an int in"):
        cur.hold(terrain.num_rows)


def test_state_of_another_size_or_range_is_refused(terrain):
    cur = TerrainCurriculum(terrain, 8, max_init_level=2)
    with pytest.raises(ValueError, match="shape"):
        cur.load_state_dict(TerrainCurriculum(terrain, 4, max_init_level=2).state_dict())
    bad = cur.state_dict()
    bad["levels"] = torch.full((8,), terrain.num_rows)
    with pytest.raises(ValueError, match="outside"):
        cur.load_state_dict(bad)
