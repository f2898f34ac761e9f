"""Newton's C-MuJoCo solver for envs that share one world, without its quadratic set-up.

On the CPU backend every env's robot lives in one MuJoCo world, all robot shapes in one negative collision
group (`LocomotionEnv._build`), which Newton compiles into contype/conaffinity masks under which no robot
geom can touch another robot geom, of its own env or any other. Newton still turns each body pair whose
shapes are all filtered into a MuJoCo `exclude`, looking both bodies up by index in `MjSpec.bodies`, a list
the bindings rebuild on every access: quadratic in the env count (21 s to build 32 A1 envs, over 15 min for
256). Those excludes change nothing under the masks, so this solver skips them.
"""

from __future__ import annotations

import numpy as np

import newton


class SharedWorldSolverMuJoCo(newton.solvers.SolverMuJoCo):
    """`SolverMuJoCo` that adds no body excludes: for `separate_worlds=False` models whose robot shapes
    share one negative collision group (their masks already keep robot geoms apart)."""

    @staticmethod
    def _find_body_collision_filter_pairs(model, selected_bodies: np.ndarray, colliding_shapes: np.ndarray):
        return []


def geoms_can_collide(mj_model, geoms_a: np.ndarray, geoms_b: np.ndarray) -> np.ndarray:
    """(len(geoms_a), len(geoms_b)) booleans: whether MuJoCo's contype/conaffinity masks let each pair collide."""
    contype = np.asarray(mj_model.geom_contype, dtype=np.int64)
    conaffinity = np.asarray(mj_model.geom_conaffinity, dtype=np.int64)
    ta, aa, tb, ab = contype[geoms_a], conaffinity[geoms_a], contype[geoms_b], conaffinity[geoms_b]
    return ((ta[:, None] & ab[None, :]) | (aa[:, None] & tb[None, :])) != 0


def robot_geom_pairs_that_can_collide(mj_model) -> int:
    """How many pairs of non-world geoms the masks let collide (0 for the env's shared world: the check that
    the skipped excludes were redundant)."""
    robot = np.flatnonzero(np.asarray(mj_model.geom_bodyid) > 0)
    return int(np.count_nonzero(np.triu(geoms_can_collide(mj_model, robot, robot), k=1)))
