"""Sphere-heightfield contacts in closed form, appended to Newton's contact buffer.

Newton's collision pipeline collides a sphere with a heightfield through its generic path: the midphase hands
every cell the sphere's box overlaps (two triangles each) to GJK/MPR against an extruded triangle prism. On an
H100 at 4096 A1 envs that one kernel took ~1.5 ms of every physics substep (~150 ms of a PPO iteration), and
three quarters of its triangle pairs were the feet's spheres (docs/benchmarks.md, 2026-12-22). A sphere against
a piecewise-linear height function needs no iteration: per triangle, the closest point (Ericson's region test)
and, for a centre below the triangle's plane inside its footprint, the depth along its normal.

`SphereHeightfieldContacts` takes the sphere-terrain pairs out of Newton's pipeline (collision filter pairs,
set on the builder before `finalize`) and writes their contacts in Newton's layout after each `collide`, so the
solver's conversion reads them like any other. One thread per sphere; per sphere the deepest contact, plus the
deepest face contact whose normal turns from it by more than ~25 degrees (a foot in the corner of a step and its
riser).
`sphere_heightfield_contacts_reference` is the NumPy reference the tests compare with.
"""

from __future__ import annotations

import numpy as np
import warp as wp

wp.set_module_options({"enable_backward": False})  # contacts are not differentiated

SECOND_CONTACT_COS = 0.9  # a second contact only where its normal turns > ~25.8 deg from the deepest's
FACE_COS = 0.9999  # ... and only from a triangle's face (an edge or vertex of a coplanar neighbour is no contact)


@wp.func
def closest_point_on_triangle(p: wp.vec3, a: wp.vec3, b: wp.vec3, c: wp.vec3) -> wp.vec3:
    """The point of triangle abc closest to p (Ericson, Real-Time Collision Detection, 5.1.5)."""
    ab = b - a
    ac = c - a
    ap = p - a
    d1 = wp.dot(ab, ap)
    d2 = wp.dot(ac, ap)
    if d1 <= 0.0 and d2 <= 0.0:
        return a
    bp = p - b
    d3 = wp.dot(ab, bp)
    d4 = wp.dot(ac, bp)
    if d3 >= 0.0 and d4 <= d3:
        return b
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        return a + ab * (d1 / (d1 - d3))
    cp = p - c
    d5 = wp.dot(ab, cp)
    d6 = wp.dot(ac, cp)
    if d6 >= 0.0 and d5 <= d6:
        return c
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        return a + ac * (d2 / (d2 - d6))
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)))
    denom = 1.0 / (va + vb + vc)
    return a + ab * (vb * denom) + ac * (vc * denom)


@wp.func
def grid_vertex(z: wp.array2d(dtype=float), row: int, col: int, hx: float, hy: float, dx: float, dy: float):
    """Grid vertex (row, col) in the heightfield's frame: x along columns, y along rows, as Newton lays it out."""
    return wp.vec3(-hx + float(col) * dx, -hy + float(row) * dy, z[row, col])


@wp.func
def cell_triangle(z: wp.array2d(dtype=float), row: int, col: int, sub: int, hx: float, hy: float, dx: float,
                  dy: float):
    """Triangle `sub` of cell (row, col), counter-clockwise seen from above, split as Newton splits it:
    (p00, p10, p11) and (p00, p11, p01)."""
    a = grid_vertex(z, row, col, hx, hy, dx, dy)
    c = grid_vertex(z, row + 1, col + 1, hx, hy, dx, dy)
    if sub == 0:
        return a, grid_vertex(z, row, col + 1, hx, hy, dx, dy), c
    return a, c, grid_vertex(z, row + 1, col, hx, hy, dx, dy)


@wp.func
def triangle_candidate(p: wp.vec3, radius: float, a: wp.vec3, b: wp.vec3, c: wp.vec3):
    """(separation of the sphere's surface from the triangle, unit normal out of the terrain, terrain point,
    whether that normal is the triangle's face normal rather than an edge's or a vertex's).

    A centre above the triangle's plane: distance to its closest point. Below it and over the triangle's
    footprint in the field's xy plane: minus the plane distance along the triangle's normal (the terrain is
    solid below its surface). Below it elsewhere: no contact from this triangle (1e30): the triangle under
    the centre answers."""
    n = wp.normalize(wp.cross(b - a, c - a))
    height = wp.dot(p - a, n)
    if height >= 0.0:
        q = closest_point_on_triangle(p, a, b, c)
        delta = p - q
        dist = wp.length(delta)
        normal = n
        if dist > 1.0e-9:
            normal = delta / dist
        return dist - radius, normal, q, wp.dot(normal, n) > FACE_COS
    if not over_footprint(p, a, b, c):
        return 1.0e30, n, a, False
    return height - radius, n, p - height * n, True  # the centre's projection onto the plane


@wp.func
def over_footprint(p: wp.vec3, a: wp.vec3, b: wp.vec3, c: wp.vec3) -> bool:
    """Whether p's (x, y) lies in the triangle's projection onto the xy plane (edges included: a point on
    the edge two triangles share answers for both, and the deeper wins)."""
    eps = 1.0e-7
    e0 = (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
    e1 = (c[0] - b[0]) * (p[1] - b[1]) - (c[1] - b[1]) * (p[0] - b[0])
    e2 = (a[0] - c[0]) * (p[1] - c[1]) - (a[1] - c[1]) * (p[0] - c[0])
    return e0 >= -eps and e1 >= -eps and e2 >= -eps


@wp.kernel
def sphere_heightfield_contacts_kernel(
    spheres: wp.array(dtype=int),
    body_q: wp.array(dtype=wp.transform),
    shape_body: wp.array(dtype=int),
    shape_transform: wp.array(dtype=wp.transform),
    shape_scale: wp.array(dtype=wp.vec3),
    shape_margin: wp.array(dtype=float),
    shape_gap: wp.array(dtype=float),
    z: wp.array2d(dtype=float),
    field_shape: int,
    field_xform: wp.transform,
    hx: float,
    hy: float,
    dx: float,
    dy: float,
    contact_max: int,
    # Newton's contact arrays, appended to
    contact_count: wp.array(dtype=int),
    out_shape0: wp.array(dtype=int),
    out_shape1: wp.array(dtype=int),
    out_point0: wp.array(dtype=wp.vec3),
    out_point1: wp.array(dtype=wp.vec3),
    out_offset0: wp.array(dtype=wp.vec3),
    out_offset1: wp.array(dtype=wp.vec3),
    out_normal: wp.array(dtype=wp.vec3),
    out_margin0: wp.array(dtype=float),
    out_margin1: wp.array(dtype=float),
    out_tids: wp.array(dtype=int),
    out_stiffness: wp.array(dtype=float),
    out_damping: wp.array(dtype=float),
    out_friction: wp.array(dtype=float),
):
    i = wp.tid()
    shape = spheres[i]
    body = shape_body[shape]
    X_wb = body_q[body]
    X_ws = wp.transform_multiply(X_wb, shape_transform[shape])
    inv_field = wp.transform_inverse(field_xform)
    p = wp.transform_point(inv_field, wp.transform_get_translation(X_ws))  # centre in the field's frame
    if not (wp.isfinite(p[0]) and wp.isfinite(p[1]) and wp.isfinite(p[2])):
        return  # a diverged env (reset by the env): no contacts, and no cell range from a NaN
    radius = shape_scale[shape][0]
    margin_t = shape_margin[field_shape]
    margin_s = shape_margin[shape]
    reach = shape_gap[field_shape] + shape_gap[shape] + margin_t + margin_s  # Newton's contact threshold
    nrow = z.shape[0]
    ncol = z.shape[1]
    r = radius + reach
    col0 = wp.max(int(wp.floor((p[0] - r + hx) / dx)), 0)
    col1 = wp.min(int(wp.floor((p[0] + r + hx) / dx)), ncol - 2)
    row0 = wp.max(int(wp.floor((p[1] - r + hy) / dy)), 0)
    row1 = wp.min(int(wp.floor((p[1] + r + hy) / dy)), nrow - 2)
    best_d = float(1.0e30)
    best_n = wp.vec3(0.0, 0.0, 1.0)
    best_q = wp.vec3(0.0)
    for row in range(row0, row1 + 1):
        for col in range(col0, col1 + 1):
            for sub in range(2):
                a, b, c = cell_triangle(z, row, col, sub, hx, hy, dx, dy)
                d, n, q, _face = triangle_candidate(p, radius, a, b, c)
                if d < best_d:
                    best_d = d
                    best_n = n
                    best_q = q
    if best_d >= reach:
        return
    # the second contact: the deepest in reach whose normal turns away from the first's
    second_d = float(1.0e30)
    second_n = wp.vec3(0.0, 0.0, 1.0)
    second_q = wp.vec3(0.0)
    for row in range(row0, row1 + 1):
        for col in range(col0, col1 + 1):
            for sub in range(2):
                a, b, c = cell_triangle(z, row, col, sub, hx, hy, dx, dy)
                d, n, q, face = triangle_candidate(p, radius, a, b, c)
                if d < second_d and face and wp.dot(n, best_n) < SECOND_CONTACT_COS:
                    second_d = d
                    second_n = n
                    second_q = q
    count = 1
    if second_d < reach:
        count = 2
    first = wp.atomic_add(contact_count, 0, count)
    inv_body = wp.transform_inverse(X_wb)
    for k in range(count):
        index = first + k
        if index >= contact_max:
            return
        n_l = best_n
        q_l = best_q
        if k == 1:
            n_l = second_n
            q_l = second_q
        n_w = wp.transform_vector(field_xform, n_l)  # from the terrain (shape0) to the sphere (shape1)
        out_shape0[index] = field_shape
        out_shape1[index] = shape
        out_point0[index] = wp.transform_point(field_xform, q_l)  # the terrain is static: world frame
        out_point1[index] = wp.transform_point(inv_body, wp.transform_get_translation(X_ws))  # the centre
        out_offset0[index] = margin_t * n_w
        out_offset1[index] = wp.transform_vector(inv_body, -(radius + margin_s) * n_w)
        out_normal[index] = n_w
        out_margin0[index] = margin_t
        out_margin1[index] = radius + margin_s
        out_tids[index] = 0
        if out_stiffness:
            out_stiffness[index] = 0.0
            out_damping[index] = 0.0
            out_friction[index] = 0.0


def heightfield_grid(model, field_shape: int) -> tuple[np.ndarray, float, float]:
    """The heightfield of `field_shape` as Newton collides it: heights (nrow, ncol) in its frame, hx, hy."""
    index = int(model.shape_heightfield_index.numpy()[field_shape])
    record = model.heightfield_data.numpy()[index]
    nrow, ncol, offset = int(record["nrow"]), int(record["ncol"]), int(record["data_offset"])
    lo, hi = np.float32(record["min_z"]), np.float32(record["max_z"])
    elevations = model.heightfield_elevations.numpy()[offset:offset + nrow * ncol].reshape(nrow, ncol)
    return (lo + elevations * (hi - lo)).astype(np.float32), float(record["hx"]), float(record["hy"])


def filter_sphere_pairs(builder, field_shape: int) -> list[int]:
    """Take every colliding sphere-`field_shape` pair out of Newton's pipeline (call before `finalize`);
    returns the sphere shapes, whose contacts `SphereHeightfieldContacts` then writes."""
    from newton import GeoType, ShapeFlags  # noqa: PLC0415

    spheres = [s for s in range(builder.shape_count)
               if s != field_shape and builder.shape_type[s] == GeoType.SPHERE
               and builder.shape_flags[s] & int(ShapeFlags.COLLIDE_SHAPES)]
    for s in spheres:
        builder.add_shape_collision_filter_pair(s, field_shape)
    return spheres


class SphereHeightfieldContacts:
    """Writes the contacts of `spheres` with the heightfield shape `field_shape` into a `newton.Contacts`."""

    def __init__(self, model, field_shape: int, spheres: list[int]):
        if not spheres:
            raise ValueError("SphereHeightfieldContacts needs at least one sphere shape")
        z, self.hx, self.hy = heightfield_grid(model, field_shape)
        nrow, ncol = z.shape
        self.dx, self.dy = 2.0 * self.hx / (ncol - 1), 2.0 * self.hy / (nrow - 1)
        self.model, self.field_shape = model, int(field_shape)
        t = model.shape_transform.numpy()[field_shape]
        self.field_xform = wp.transform(wp.vec3(*t[:3]), wp.quat(*t[3:]))
        self.z = wp.array(z, dtype=float, device=model.device)
        self.spheres = wp.array(np.asarray(spheres, dtype=np.int32), dtype=int, device=model.device)

    def append(self, state, contacts) -> None:
        """Append this step's sphere-heightfield contacts (after `CollisionPipeline.collide` filled the rest)."""
        m, c = self.model, contacts
        wp.launch(
            sphere_heightfield_contacts_kernel,
            dim=self.spheres.shape[0],
            inputs=[self.spheres, state.body_q, m.shape_body, m.shape_transform, m.shape_scale, m.shape_margin,
                    m.shape_gap, self.z, self.field_shape, self.field_xform, self.hx, self.hy, self.dx, self.dy,
                    c.rigid_contact_max],
            outputs=[c.rigid_contact_count, c.rigid_contact_shape0, c.rigid_contact_shape1, c.rigid_contact_point0,
                     c.rigid_contact_point1, c.rigid_contact_offset0, c.rigid_contact_offset1, c.rigid_contact_normal,
                     c.rigid_contact_margin0, c.rigid_contact_margin1, c.rigid_contact_tids, c.rigid_contact_stiffness,
                     c.rigid_contact_damping, c.rigid_contact_friction],
            device=m.device,
        )


def _closest_point_on_triangle(p, a, b, c):
    """The reference's own way (not Ericson's regions): the plane projection if it falls inside the triangle,
    else the nearest of the three edges' clamped projections."""
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n)
    onto = p - ((p - a) @ n) * n
    if all(np.cross(v - u, onto - u) @ n >= 0 for u, v in ((a, b), (b, c), (c, a))):
        return onto
    best = None
    for u, v in ((a, b), (b, c), (c, a)):
        t = np.clip((p - u) @ (v - u) / ((v - u) @ (v - u)), 0.0, 1.0)
        q = u + t * (v - u)
        if best is None or np.linalg.norm(p - q) < np.linalg.norm(p - best):
            best = q
    return best


def _over_footprint(p, a, b, c, eps=1e-7) -> bool:
    cross = [(v[0] - u[0]) * (p[1] - u[1]) - (v[1] - u[1]) * (p[0] - u[0]) for u, v in ((a, b), (b, c), (c, a))]
    return min(cross) >= -eps


def sphere_heightfield_contacts_reference(z: np.ndarray, hx: float, hy: float, center: np.ndarray, radius: float,
                                          reach: float = 0.0) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """NumPy reference, over every triangle of the field (float64): [(separation, normal, terrain point)] of
    the sphere at `center` (field frame), the deepest first, at most two, each with separation < `reach`."""
    nrow, ncol = z.shape
    dx, dy = 2 * hx / (ncol - 1), 2 * hy / (nrow - 1)
    p = np.asarray(center, dtype=np.float64)
    candidates = []
    for row in range(nrow - 1):
        for col in range(ncol - 1):
            v = {(i, j): np.array([-hx + (col + j) * dx, -hy + (row + i) * dy, z[row + i, col + j]], np.float64)
                 for i in (0, 1) for j in (0, 1)}
            for a, b, c in ((v[0, 0], v[0, 1], v[1, 1]), (v[0, 0], v[1, 1], v[1, 0])):
                n = np.cross(b - a, c - a)
                n /= np.linalg.norm(n)
                height = (p - a) @ n
                if height >= 0:
                    q = _closest_point_on_triangle(p, a, b, c)
                    dist = np.linalg.norm(p - q)
                    normal = (p - q) / dist if dist > 1e-9 else n
                    candidates.append((dist - radius, normal, q, normal @ n > FACE_COS))
                elif _over_footprint(p, a, b, c):
                    candidates.append((height - radius, n, p - height * n, True))
    if not candidates:
        return []
    first = min(candidates, key=lambda t: t[0])
    if first[0] >= reach:
        return []
    turned = [t for t in candidates if t[3] and t[1] @ first[1] < SECOND_CONTACT_COS]
    out = [first]
    if turned:
        second = min(turned, key=lambda t: t[0])
        if second[0] < reach:
            out.append(second)
    return [t[:3] for t in out]


__all__ = ["FACE_COS", "SECOND_CONTACT_COS", "SphereHeightfieldContacts", "filter_sphere_pairs", "heightfield_grid",
           "sphere_heightfield_contacts_kernel", "sphere_heightfield_contacts_reference"]
