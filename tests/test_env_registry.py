"""Task registry, config overrides, timing and asset lookup (no simulation)."""

import shutil

import pytest

import tasks
from tasks import assets
from tasks.rewards import REWARD_TERMS


def test_list_names_registered_tasks():
    assert {"a1", "a1_flat"} <= set(tasks.list())


def test_unknown_task_lists_registered():
    with pytest.raises(KeyError) as err:
        tasks.get_cfg("a2_flat")
    msg = str(err.value)
    assert "a1_flat" in msg and "a1" in msg


def test_a1_values():
    cfg = tasks.get_cfg("a1")
    assert cfg.control.stiffness == {"joint": 20.0} and cfg.control.damping == {"joint": 0.5}
    assert cfg.control.action_scale == 0.25
    assert cfg.rewards.torques == -0.0002 and cfg.rewards.dof_pos_limits == -10.0
    assert cfg.terrain.mesh_type == "heightfield" and tasks.get_cfg("a1_flat").terrain.mesh_type == "plane"
    assert (cfg.sim.dt, cfg.sim.decimation) == (0.005, 4)
    for name in REWARD_TERMS:
        assert isinstance(getattr(cfg.rewards, name), float)


def test_rough_tasks_start_every_robot_on_level_0():
    # the start of every rough run that climbed (A1, ANYmal-C, Cassie; docs/benchmarks.md); legged_gym draws 0-5
    for name in ("a1", "anymal_c", "anymal_b", "cassie"):
        cfg = tasks.get_cfg(name)
        assert cfg.terrain.curriculum and cfg.terrain.max_init_terrain_level == 0, name
    assert tasks.get_cfg("anymal_c", **{"terrain.max_init_terrain_level": 5}).terrain.max_init_terrain_level == 5


def test_dotted_and_nested_overrides():
    cfg = tasks.get_cfg("a1_flat", **{"rewards.torques": -2e-4, "env.num_envs": 8}, commands={"resampling_time": 4})
    assert cfg.rewards.torques == -2e-4 and cfg.env.num_envs == 8
    assert cfg.commands.resampling_time == 4.0 and isinstance(cfg.commands.resampling_time, float)
    cfg = tasks.get_cfg("a1_flat", **{"commands.ranges.lin_vel_x": [0.0, 2.0]})
    assert cfg.commands.ranges.lin_vel_x == (0.0, 2.0)


def test_unknown_override_names_key_and_suggests():
    with pytest.raises(KeyError) as err:
        tasks.get_cfg("a1_flat", **{"rewards.torque": -1.0})
    msg = str(err.value)
    assert "rewards.torque" in msg and "rewards.torques" in msg
    with pytest.raises(KeyError, match="bogus"):
        tasks.get_cfg("a1_flat", bogus=1)
    with pytest.raises(TypeError):
        tasks.get_cfg("a1_flat", **{"rewards.only_positive_rewards": 1})


@pytest.mark.parametrize(("hz", "dt", "decimation"), [(50, 0.005, 4), (500, 0.002, 1), (100, 0.005, 2)])
def test_policy_hz_rederives_timing(hz, dt, decimation):
    cfg = tasks.get_cfg("a1_flat", **{"sim.policy_hz": hz})
    assert cfg.sim.decimation == decimation
    assert cfg.sim.dt == pytest.approx(dt)
    assert cfg.policy_dt == pytest.approx(1.0 / hz)


def test_short_aliases():
    cfg = tasks.get_cfg("a1_flat", policy_hz=500, seed=7)
    assert (cfg.sim.dt, cfg.sim.decimation, cfg.env.seed) == (pytest.approx(0.002), 1, 7)


def test_asset_override_and_missing_file(tmp_path, monkeypatch):
    cfg = tasks.get_cfg("a1_flat")
    installed = assets.urdf_path(cfg.asset)
    monkeypatch.setenv(assets.ASSETS_ENV_VAR, str(tmp_path))
    with pytest.raises(FileNotFoundError) as err:
        assets.urdf_path(cfg.asset)
    assert assets.ASSETS_ENV_VAR in str(err.value) and "a1.urdf" in str(err.value)
    target = tmp_path / cfg.asset.urdf
    target.parent.mkdir(parents=True)
    shutil.copy(installed, target)
    assert assets.urdf_path(cfg.asset) == target
    xml = assets.load_urdf_xml(cfg.asset)
    assert "<visual" not in xml and "FR_calf_joint" in xml
