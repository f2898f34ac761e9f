"""warp_terrain.sphere_contacts: the closed-form sphere-heightfield contacts against their NumPy reference (random
fields and spheres, a rotated and shifted field frame), against Newton's own pipeline on the same model, and in
the A1 env (`sim.analytic_sphere_contacts`, which takes the feet out of Newton's pipeline)."""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp

from warp_terrain.sphere_contacts import (
    SECOND_CONTACT_COS,
    sphere_heightfield_contacts_kernel,
    sphere_heightfield_contacts_reference,
)


def _quat_z(angle: float) -> np.ndarray:
    return np.array([0.0, 0.0, np.sin(angle / 2), np.cos(angle / 2)])


def _rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    u, w = q[:3], q[3]
    return v + 2 * w * np.cross(u, v) + 2 * np.cross(u, np.cross(u, v))


def _random_field(rng, nrow=9, ncol=11):
    z = rng.uniform(-0.05, 0.05, size=(nrow, ncol)).astype(np.float32)
    z[:, ncol // 2:] += 0.12  # a step across the rows: steep triangles, concave and convex edges
    return z


DEVICES = ["cpu"] + (["cuda:0"] if wp.is_cuda_available() else [])


def _launch(z, hx, hy, field_pos, field_rot, centers_w, radii, body_rot, local_offset, contact_max=64, dev="cpu"):
    """Run the kernel on `dev` for spheres s = 0..n-1 (shape n is the field), each on its own body rotated by
    body_rot and offset by local_offset from its body origin; returns the contact arrays as NumPy."""
    n = len(centers_w)
    body_pos = centers_w - np.stack([_rotate(body_rot, local_offset)] * n)
    body_q = wp.array([wp.transform(wp.vec3(*p), wp.quat(*body_rot)) for p in body_pos], dtype=wp.transform,
                      device=dev)
    shape_tf = [wp.transform(wp.vec3(*local_offset), wp.quat_identity())] * n + [wp.transform_identity()]
    scale = [wp.vec3(r, 0.0, 0.0) for r in radii] + [wp.vec3(1.0)]
    nrow, ncol = z.shape
    out = {k: wp.zeros(contact_max, dtype=t, device=dev) for k, t in
           (("shape0", int), ("shape1", int), ("point0", wp.vec3), ("point1", wp.vec3), ("offset0", wp.vec3),
            ("offset1", wp.vec3), ("normal", wp.vec3), ("margin0", float), ("margin1", float), ("tids", int),
            ("stiffness", float), ("damping", float), ("friction", float))}
    count = wp.zeros(1, dtype=int, device=dev)
    wp.launch(sphere_heightfield_contacts_kernel, dim=n, device=dev,
              inputs=[wp.array(np.arange(n, dtype=np.int32), dtype=int, device=dev), body_q,
                      wp.array(np.r_[np.arange(n), -1].astype(np.int32), dtype=int, device=dev),
                      wp.array(shape_tf, dtype=wp.transform, device=dev), wp.array(scale, dtype=wp.vec3, device=dev),
                      wp.zeros(n + 1, dtype=float, device=dev), wp.zeros(n + 1, dtype=float, device=dev),
                      wp.array(z, dtype=float, device=dev), n,
                      wp.transform(wp.vec3(*field_pos), wp.quat(*field_rot)), hx, hy, 2 * hx / (ncol - 1),
                      2 * hy / (nrow - 1), contact_max],
              outputs=[count, *out.values()])
    res = {k: v.numpy() for k, v in out.items()}
    res["count"] = int(count.numpy()[0])
    res["body_q"] = body_q.numpy()
    return res


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_kernel_matches_its_numpy_reference(seed, device):
    rng = np.random.default_rng(seed)
    z = _random_field(rng)
    nrow, ncol = z.shape
    hx, hy = 0.5, 0.4
    field_pos, field_rot = np.array([0.3, -0.2, 0.1]), _quat_z(0.7)
    n = 48
    local = np.column_stack([rng.uniform(-hx + 0.1, hx - 0.1, n), rng.uniform(-hy + 0.1, hy - 0.1, n)])
    radii = rng.uniform(0.02, 0.06, n)
    dx = 2 * hx / (ncol - 1)
    surface = np.array([z[min(int((y + hy) / (2 * hy / (nrow - 1))), nrow - 1), min(int((x + hx) / dx), ncol - 1)]
                        for x, y in local])
    heights = surface + rng.uniform(-0.05, 0.06, n)  # above, touching and sunk into the surface
    centers_l = np.column_stack([local, heights])
    centers_w = np.stack([_rotate(field_rot, c) for c in centers_l]) + field_pos
    body_rot = np.array([0.2, -0.1, 0.3, 0.9]) / np.linalg.norm([0.2, -0.1, 0.3, 0.9])  # any body frame
    res = _launch(z, hx, hy, field_pos, field_rot, centers_w, radii, body_rot, np.array([0.01, -0.02, 0.03]),
                  dev=device)
    got: dict[int, list] = {}
    for k in range(res["count"]):
        s = int(res["shape1"][k])
        assert res["shape0"][k] == n  # the field is shape0, the sphere shape1
        n_w = res["normal"][k]
        # the sphere's centre from its body frame, the separation as MuJoCo's conversion computes it
        q = res["body_q"][s]
        centre = _rotate(q[3:], res["point1"][k]) + q[:3]
        np.testing.assert_allclose(centre, centers_w[s], atol=1e-5)
        np.testing.assert_allclose(_rotate(q[3:], res["offset1"][k]), -radii[s] * n_w, atol=1e-6)
        assert res["margin1"][k] == pytest.approx(radii[s]) and res["margin0"][k] == 0
        separation = (centre - res["point0"][k]) @ n_w - radii[s]
        got.setdefault(s, []).append((separation, n_w, res["point0"][k]))
    touching = pairs = 0
    for s in range(n):
        ref = sphere_heightfield_contacts_reference(z, hx, hy, centers_l[s], radii[s])
        mine = got.get(s, [])
        assert len(mine) == len(ref), (s, mine, ref)
        for (d, n_w, p), (rd, rn, rp) in zip(mine, ref, strict=True):
            assert d == pytest.approx(rd, abs=2e-5)
            np.testing.assert_allclose(n_w, _rotate(field_rot, rn), atol=2e-3)  # float32: (p - q) / |p - q| near edges
            np.testing.assert_allclose(p, _rotate(field_rot, rp) + field_pos, atol=2e-5)
        if len(mine) == 2:
            pairs += 1
            assert mine[0][1] @ mine[1][1] < SECOND_CONTACT_COS and mine[0][0] <= mine[1][0] + 1e-6
        touching += bool(ref)
    assert 10 <= touching < n and pairs >= 1  # spheres clear of the terrain, touching it, in a corner


def test_a_sphere_on_a_plane_of_the_field():
    """On a flat (tilted) field the contact is the plane's: separation = height along the normal - radius."""
    nrow, ncol, hx, hy = 5, 6, 0.5, 0.4
    slope = 0.3
    xs = np.linspace(-hx, hx, ncol)
    z = np.tile((slope * xs).astype(np.float32), (nrow, 1))
    normal = np.array([-slope, 0.0, 1.0]) / np.hypot(slope, 1.0)
    centres = np.array([[0.05, 0.02, slope * 0.05 + 0.03], [-0.11, -0.07, slope * -0.11 - 0.01]])
    res = _launch(z, hx, hy, np.zeros(3), np.array([0, 0, 0, 1.0]), centres, [0.04, 0.04],
                  np.array([0, 0, 0, 1.0]), np.zeros(3))
    assert res["count"] == 2
    for k in range(2):
        s = res["shape1"][k]
        np.testing.assert_allclose(res["normal"][k], normal, atol=1e-5)
        along = (centres[s] - np.array([0, 0, 0])) @ normal  # the plane passes through the origin
        separation = (centres[s] - res["point0"][k]) @ normal - 0.04
        assert separation == pytest.approx(along - 0.04, abs=1e-5)


def _field_and_spheres(z, hx, hy, centres, radius, analytic: bool):
    """A Newton model: the heightfield z (frame at the origin) and one free body with a sphere per centre; with
    `analytic` the sphere-field pairs are filtered out of Newton's pipeline, which then finds none of them."""
    import newton

    from warp_terrain.sphere_contacts import filter_sphere_pairs

    builder = newton.ModelBuilder()
    builder.rigid_gap = 0.0
    for c in centres:
        body = builder.add_body(xform=wp.transform(wp.vec3(*c), wp.quat_identity()))
        builder.add_shape_sphere(body, radius=radius)
    nrow, ncol = z.shape
    field = newton.Heightfield(data=z, nrow=nrow, ncol=ncol, hx=hx, hy=hy, min_z=float(z.min()), max_z=float(z.max()))
    ground = builder.add_shape_heightfield(heightfield=field)
    spheres = filter_sphere_pairs(builder, ground) if analytic else []
    return builder.finalize(device="cpu"), ground, spheres


def _separations(model, contacts) -> dict[int, list[tuple[float, np.ndarray]]]:
    """Per sphere shape: (separation as MuJoCo's conversion computes it, normal out of the terrain) of every
    contact with the terrain (the model's last shape)."""
    n = int(contacts.rigid_contact_count.numpy()[0])
    body_q, shape_body = model.body_q.numpy(), model.shape_body.numpy()
    out: dict[int, list] = {}
    for k in range(n):
        s0, s1 = (int(v) for v in (contacts.rigid_contact_shape0.numpy()[k], contacts.rigid_contact_shape1.numpy()[k]))
        if model.shape_count - 1 not in (s0, s1):
            continue  # two spheres that touch: not the terrain's
        normal = contacts.rigid_contact_normal.numpy()[k]
        points = []
        for shape, point in ((s0, contacts.rigid_contact_point0.numpy()[k]),
                             (s1, contacts.rigid_contact_point1.numpy()[k])):
            b = shape_body[shape]
            points.append(point if b < 0 else _rotate(body_q[b][3:], point) + body_q[b][:3])
        sep = (points[1] - points[0]) @ normal - contacts.rigid_contact_margin0.numpy()[k] \
            - contacts.rigid_contact_margin1.numpy()[k]
        sphere, sign = (s1, 1.0) if s0 == model.shape_count - 1 else (s0, -1.0)
        out.setdefault(sphere, []).append((float(sep), sign * normal))
    return out


def test_the_closed_form_agrees_with_newtons_pipeline():
    """Spheres resting on a smooth random field: the deepest contact of Newton's GJK/MPR path and the closed
    form's have the same separation and normal, and the analytic model's pipeline leaves the pairs to it."""
    import newton

    from warp_terrain.sphere_contacts import SphereHeightfieldContacts

    rng = np.random.default_rng(3)
    nrow, ncol, hx, hy = 9, 11, 0.5, 0.4
    ys, xs = np.meshgrid(np.linspace(-hy, hy, nrow), np.linspace(-hx, hx, ncol), indexing="ij")
    z = (0.04 * np.sin(3 * xs) * np.cos(4 * ys) + 0.1 * xs).astype(np.float32)
    radius, n = 0.03, 12
    local = np.column_stack([rng.uniform(-0.35, 0.35, n), rng.uniform(-0.3, 0.3, n)])
    ground_z = [0.04 * np.sin(3 * x) * np.cos(4 * y) + 0.1 * x for x, y in local]
    centres = np.column_stack([local, np.asarray(ground_z) + radius * rng.uniform(0.8, 1.1, n)])
    model, ground, _ = _field_and_spheres(z, hx, hy, centres, radius, analytic=False)
    state = model.state()
    pipeline = newton.CollisionPipeline(model)
    contacts = pipeline.contacts()
    pipeline.collide(state, contacts)
    newton_seps = _separations(model, contacts)
    model_a, ground_a, spheres = _field_and_spheres(z, hx, hy, centres, radius, analytic=True)
    assert spheres == list(range(n)) and ground_a == ground
    state_a = model_a.state()
    pipeline_a = newton.CollisionPipeline(model_a)
    contacts_a = pipeline_a.contacts()
    pipeline_a.collide(state_a, contacts_a)
    assert not _separations(model_a, contacts_a)  # the sphere-terrain pairs are filtered out of Newton's pipeline
    SphereHeightfieldContacts(model_a, ground_a, spheres).append(state_a, contacts_a)
    ours = _separations(model_a, contacts_a)
    assert 4 <= len(newton_seps) and set(ours) == set(newton_seps)
    for s, found in newton_seps.items():
        d_newton, n_newton = min(found, key=lambda t: t[0])
        d_ours, n_ours = ours[s][0]
        assert d_ours == pytest.approx(d_newton, abs=1e-6), s  # 2026-12-22: within 1e-8 m, normals 5e-7
        np.testing.assert_allclose(n_ours, n_newton, atol=1e-4)


def test_analytic_sphere_contacts_need_a_heightfield_and_newtons_contacts():
    import tasks

    with pytest.raises(ValueError, match="sim.analytic_sphere_contacts needs a heightfield and Newton's contacts.*"
                                         "backend 'mujoco_cpu'"):
        tasks.make("a1", num_envs=2, device="cpu", **{"sim.analytic_sphere_contacts": True})
    with pytest.raises(ValueError, match="sim.analytic_sphere_contacts needs .*a plane"):
        tasks.make("a1_flat", num_envs=2, device="cpu", **{"sim.backend": "warp", "sim.analytic_sphere_contacts": True})


def test_a_non_finite_sphere_gets_no_contact():
    """A diverged env's NaN or infinite pose writes nothing (and scans no cells), beside a sphere that touches."""
    z = np.zeros((5, 6), np.float32)
    centres = np.array([[0.0, 0.0, 0.01], [np.nan, 0.0, 0.0], [np.inf, -np.inf, 0.0]])
    res = _launch(z, 0.5, 0.4, np.zeros(3), np.array([0, 0, 0, 1.0]), centres, [0.02] * 3,
                  np.array([0, 0, 0, 1.0]), np.zeros(3))
    assert res["count"] == 1 and res["shape1"][0] == 0
