"""Cassie and MIT Humanoid tasks: observation sizes, timing, and standing 2 s with zero actions."""

from __future__ import annotations

import pytest
import torch

import tasks
from tasks.mjcf_models import CASSIE, MIT_HUMANOID

STILL = {"domain_rand.push_robots": False, "domain_rand.randomize_friction": False,
         "domain_rand.randomize_base_mass": False, "init_state.joint_pos_scale_range": (1.0, 1.0),
         "init_state.base_vel_range": 0.0, "init_state.xy_offset_range": 0.0}
# Cassie on its own (pyramid-stairs) terrain, small map, level 0: it stands on a tile's flat platform
TERRAIN = {"cassie": {"terrain.num_rows": 2, "terrain.num_cols": 2, "terrain.max_init_terrain_level": 0},
           "humanoid": {}}


@pytest.mark.parametrize("task, robot, obs, actions, dt, decimation", [
    ("cassie", CASSIE, 169, 12, 0.02, 4),
    ("humanoid", MIT_HUMANOID, 38, 10, 0.01, 10),  # PBRS layout
])
def test_stands_two_seconds_with_zero_actions(task, robot, obs, actions, dt, decimation):
    env = tasks.make(task, num_envs=2, device="cpu", **STILL, **TERRAIN[task])
    assert (env.num_obs, env.num_actions, env.decimation) == (obs, actions, decimation)
    assert env.dt == pytest.approx(dt)
    assert env.robot.joint_names == list(robot.joint_names)
    zeros = torch.zeros(2, actions)
    heights = []
    for _ in range(round(2.0 / env.dt)):
        _, _, done, _ = env.step(zeros)
        assert not done.any(), "nothing may terminate while standing"
        heights.append(env.base_pos_t[:, 2] - env.env_origins[:, 2])
    h = torch.stack(heights[len(heights) // 4:])
    assert (h > 0.8 * robot.standing_height).all() and (h < 1.1 * robot.standing_height).all(), (h.min(), h.max())
    import warp as wp

    assert (wp.to_torch(env.proj_gravity)[:, 2] < -0.9).all(), "the base must stay upright"


def test_humanoid_training_defaults():
    from tasks.cli import parse_train_args

    train, task = parse_train_args(["task=humanoid", "device=cpu", "actor=mlp"])
    assert train.policy.actor_hidden_dims == [256, 256, 256] and train.ppo.learning_rate == 1e-5
    assert train.ppo.schedule == "adaptive"
    train, _ = parse_train_args(["task=humanoid", "device=cpu"])  # the PopSAN's fixed rate goes over the task's
    assert train.ppo.schedule == "fixed" and train.ppo.learning_rate == 3e-4
    assert task.sim.dt == pytest.approx(0.001) and task.sim.decimation == 10


def test_the_most_specific_gain_key_wins_whatever_the_order():
    from tasks.robots import _match

    for table in ({"joint": 20.0, "knee_joint": 30.0}, {"knee_joint": 30.0, "joint": 20.0}):
        assert _match("FL_knee_joint", table, "kp") == 30.0
        assert _match("FL_hip_joint", table, "kp") == 20.0
    with pytest.raises(KeyError, match="no kp entry matches joint 'toe'"):
        _match("toe", {"joint": 20.0}, "kp")
