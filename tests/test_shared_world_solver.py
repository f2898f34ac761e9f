"""The CPU backend's shared-world solver: no MuJoCo excludes (their set-up was quadratic in the env count),
and the contype/conaffinity masks alone keep every robot geom from touching another robot's or its own."""

import warnings

import numpy as np
import pytest

import tasks
from tasks.shared_world_solver import SharedWorldSolverMuJoCo, geoms_can_collide, robot_geom_pairs_that_can_collide


@pytest.mark.parametrize("task", ["a1_flat", "anymal_c", "cassie", "humanoid"])
def test_shared_world_masks_separate_robots_without_excludes(task):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = tasks.make(task, num_envs=3, device="cpu")
    assert isinstance(env.solver, SharedWorldSolverMuJoCo)
    m = env.solver.mj_model
    assert m.nexclude == 0
    assert robot_geom_pairs_that_can_collide(m) == 0
    # ...while every robot geom that collides at all can still touch the ground
    ct, ca, body = (np.asarray(a) for a in (m.geom_contype, m.geom_conaffinity, m.geom_bodyid))
    ground = np.flatnonzero(body == 0)
    robot = np.flatnonzero((body > 0) & ((ct != 0) | (ca != 0)))
    assert len(robot) >= 3 * 4
    assert np.all(geoms_can_collide(m, robot, ground).any(axis=1))


def test_pair_counter_sees_colliding_masks():
    class Model:
        geom_contype = [1, 1, 2, 1]
        geom_conaffinity = [1, 1, 0, 0]
        geom_bodyid = [0, 1, 2, 3]

    # robot geoms 1, 2, 3: (1, 3) collide through 1's affinity, (1, 2) and (2, 3) cannot
    assert robot_geom_pairs_that_can_collide(Model) == 1
