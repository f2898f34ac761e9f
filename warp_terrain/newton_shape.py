"""Adding the terrain to a `newton.ModelBuilder` as a static collision shape.

The heightfield becomes a `newton.Heightfield` shape, which `SolverMuJoCo` exports as a MuJoCo
hfield geom (MuJoCo collides it with every convex geom). Newton / MuJoCo lay a heightfield out as
(nrow, ncol) = (y, x) with the geom frame at its centre, so our (nx, ny) array is transposed and
the shape is placed at the centre of the sampled area: x in [-border, (nx - 1) hs - border].

Call these on the top-level builder (outside `begin_world`), so the shape is global (world -1)
and shared by all worlds.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .terrain import Terrain


def _shape_cfg(newton, friction: float, restitution: float):
    cfg = newton.ModelBuilder.ShapeConfig()
    cfg.mu = float(friction)
    cfg.restitution = float(restitution)
    return cfg


def terrain_heightfield(terrain: Terrain):
    """The terrain as a `newton.Heightfield` and the world transform of its centre."""
    import newton

    h = terrain.heights_numpy().astype(np.float32)
    nx, ny = h.shape
    hs = terrain.horizontal_scale
    hx, hy = 0.5 * (nx - 1) * hs, 0.5 * (ny - 1) * hs
    lo, hi = float(h.min()), float(h.max())
    if hi <= lo:  # a flat field: give it a tiny range so MuJoCo's hfield size stays positive
        hi = lo + terrain.vertical_scale
    field = newton.Heightfield(data=np.ascontiguousarray(h.T), nrow=ny, ncol=nx, hx=hx, hy=hy, min_z=lo, max_z=hi)
    xform = wp.transform(wp.vec3(hx - terrain.border, hy - terrain.border, 0.0), wp.quat_identity())
    return field, xform


def add_terrain_to_builder(builder, terrain: Terrain, friction: float = 1.0, restitution: float = 0.0) -> int:
    """Add the terrain (a heightfield, or a ground plane when mesh_type == "plane"); returns the shape index."""
    if terrain.is_plane:
        return add_plane_to_builder(builder, friction=friction, restitution=restitution)
    import newton

    field, xform = terrain_heightfield(terrain)
    return builder.add_shape_heightfield(
        xform=xform, heightfield=field, cfg=_shape_cfg(newton, friction, restitution), label="terrain"
    )


def add_plane_to_builder(builder, friction: float = 1.0, restitution: float = 0.0) -> int:
    """Add an infinite ground plane at z = 0; returns the shape index."""
    import newton

    return builder.add_ground_plane(cfg=_shape_cfg(newton, friction, restitution), label="ground")
