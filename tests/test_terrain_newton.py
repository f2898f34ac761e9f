"""Newton integration: boxes dropped on the heightfield come to rest at the terrain's height (SolverMuJoCo)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import warp as wp

import newton
from warp_terrain import HeightScanner, Terrain, TerrainCfg, add_plane_to_builder, add_terrain_to_builder
from warp_terrain.newton_shape import terrain_heightfield

wp.config.quiet = True
HALF = 0.1  # box half size [m]


@pytest.fixture(scope="module")
def terrain() -> Terrain:
    # row 0 / row 1 = d 0 / 0.5; column 0 slope (centre high), column 1 stairs (centre high)
    cfg = TerrainCfg(num_rows=2, num_cols=2, tile_length=4.0, tile_width=4.0, border=0.3, platform_size=1.0,
                     proportions={"stairs_down": 1.0, "slope_down": 1.0})  # fmt: skip
    return Terrain(cfg, device="cpu")


def run_solver(builder, steps, dt, use_mujoco_cpu, device, newton_contacts=False):
    """SolverMuJoCo on the finished model for `steps` steps with no control: the final State.
    `newton_contacts`: Newton's CollisionPipeline detects the contacts every step, as the env does on rough terrain."""
    model = builder.finalize(device=device)
    solver = newton.solvers.SolverMuJoCo(model, use_mujoco_cpu=use_mujoco_cpu, use_mujoco_contacts=not newton_contacts)
    pipeline = newton.CollisionPipeline(model) if newton_contacts else None
    contacts = pipeline.contacts() if newton_contacts else None
    s0, s1, control = model.state(), model.state(), model.control()
    for _ in range(steps):
        s0.clear_forces()
        if pipeline is not None:
            pipeline.collide(s0, contacts)
        solver.step(s0, s1, control, contacts, dt)
        s0, s1 = s1, s0
    return s0


def simulate(builder_fn, starts, steps=400, dt=0.004, use_mujoco_cpu=True, device="cpu", newton_contacts=False):
    builder = newton.ModelBuilder()
    builder_fn(builder)
    for x, y, z in starts:
        body = builder.add_body(xform=wp.transform(wp.vec3(x, y, z), wp.quat_identity()))
        builder.add_shape_box(body, hx=HALF, hy=HALF, hz=HALF)
    state = run_solver(builder, steps, dt, use_mujoco_cpu, device, newton_contacts)
    return state.body_q.numpy(), state.body_qd.numpy()


def test_heightfield_shape_layout(terrain):
    assert terrain.tile_types == ["slope_down", "stairs_down"]
    field, xform = terrain_heightfield(terrain)
    h = terrain.heights_numpy()
    assert (field.nrow, field.ncol) == (terrain.ny, terrain.nx)  # Newton / MuJoCo: rows along y
    assert field.hx == pytest.approx(0.5 * (terrain.nx - 1) * 0.1)
    assert field.min_z == pytest.approx(h.min()) and field.max_z == pytest.approx(h.max())
    world = field.min_z + field.data * (field.max_z - field.min_z)
    assert np.allclose(world.T, h, atol=1e-6)
    p = wp.transform_get_translation(xform)
    assert p[0] - field.hx == pytest.approx(-terrain.border) and p[1] - field.hy == pytest.approx(-terrain.border)


def drop_boxes(terrain, **solver):
    """0.2 m boxes dropped on a stair tread and the slope: final poses, velocities, expected rest heights, starts."""
    scanner = HeightScanner(terrain, 1, "cpu")
    # a stair tread of the d = 0.5 stairs tile (1.0 m from its edge, step 3 of 0.14 m) and the
    # middle of the d = 0.5 slope (0.2 rise per metre), 0.3 m / 0.05 m above the surface
    starts_xy = np.array([[4.0 + 1.05, 4.0 + 2.0], [4.0 + 0.7, 2.0]])
    ground = scanner.heights_at(torch.from_numpy(starts_xy.astype(np.float32))).numpy()
    assert ground[0] == pytest.approx(3 * 0.14, abs=1e-6) and ground[1] == pytest.approx(0.2 * 0.7, abs=1e-6)
    starts = [(x, y, z + HALF + lift) for (x, y), z, lift in zip(starts_xy, ground, (0.3, 0.05))]
    device = solver.get("device", "cpu")
    field = terrain if device == "cpu" else Terrain(terrain.cfg, device=device)
    q, qd = simulate(lambda b: add_terrain_to_builder(b, field, friction=1.0), starts, **solver)
    under = scanner.heights_at(torch.from_numpy(q[:, :2].copy())).numpy()
    # on a 0.2 slope the box's centre sits HALF / cos(atan 0.2) above the surface point below it
    expected = under + HALF * np.array([1.0, np.sqrt(1 + 0.2**2)])
    return q, qd, expected, starts_xy


def test_boxes_rest_on_stairs_and_slope(terrain):
    """MuJoCo (C backend, CPU) on the hfield: rest heights equal the sampled terrain height + half size."""
    q, qd, expected, starts_xy = drop_boxes(terrain)
    assert np.abs(q[:, 2] - expected).max() < 0.01, (q[:, 2], expected)
    assert np.abs(qd).max() < 0.05  # at rest
    assert np.abs(q[:, :2] - starts_xy).max() < 0.1  # friction 1 holds the box on the slope


@pytest.mark.parametrize("device", ["cpu", pytest.param("cuda:0", marks=pytest.mark.skipif(
    not wp.is_cuda_available(), reason="CUDA not available"))])
def test_boxes_rest_on_the_heightfield_with_newton_contacts(terrain, device):
    """MuJoCo Warp fed by Newton's CollisionPipeline (the env's rough-terrain set-up) rests the boxes as C MuJoCo
    does (0.1 mm; CPU, 2026-12-14); with MuJoCo Warp's own heightfield contacts the same drop ends 0.074 m high on
    the tread and 1.94 m below the slope, 4.3 m from its start, still moving at 24 m/s."""
    q, qd, expected, starts_xy = drop_boxes(terrain, use_mujoco_cpu=False, device=device, newton_contacts=True)
    assert np.abs(q[:, 2] - expected).max() < 0.01, (q[:, 2], expected)
    assert np.abs(qd).max() < 0.05
    assert np.abs(q[:, :2] - starts_xy).max() < 0.1


def test_plane_option():
    q, _ = simulate(lambda b: add_plane_to_builder(b, friction=1.0), [(0.3, -0.2, 0.5)], steps=250)
    assert q[0, 2] == pytest.approx(HALF, abs=0.005)
    plane = Terrain(TerrainCfg(mesh_type="plane"), device="cpu")
    builder = newton.ModelBuilder()
    shape = add_terrain_to_builder(builder, plane)
    assert builder.shape_type[shape] == newton.GeoType.PLANE


def drop_feet(terrain: Terrain, use_mujoco_cpu: bool, device: str, steps: int = 300, dt: float = 0.004):
    """A sphere (the A1's and ANYmal's feet) and a lying capsule (their shanks) dropped 0.3 m onto a stair
    tread and the slope: (rest heights above the terrain under them minus their radius, xy drift). The
    sphere on the slope rolls (drift not meaningful); on the slope its centre sits r / cos - r = 1 mm high."""
    scanner = HeightScanner(terrain, 1, "cpu")
    starts_xy = np.array([[4.0 + 1.05, 4.0 + 2.0], [4.0 + 0.7, 2.0], [4.0 + 1.05, 4.0 + 2.0], [4.0 + 0.7, 2.0]])
    ground = scanner.heights_at(torch.from_numpy(starts_xy.astype(np.float32))).numpy()
    builder = newton.ModelBuilder()
    add_terrain_to_builder(builder, terrain if device == "cpu" else Terrain(terrain.cfg, device=device), friction=1.0)
    radius = np.array([0.05, 0.05, 0.02, 0.02])
    lying = wp.quat_from_axis_angle(wp.vec3(0.0, 1.0, 0.0), 0.5 * np.pi)
    for i, ((x, y), z) in enumerate(zip(starts_xy, ground)):
        # the capsules 0.5 m beside the spheres (same tread, same slope), so that they do not touch
        body = builder.add_body(xform=wp.transform(wp.vec3(x, y + (0.5 if i >= 2 else 0.0), z + 0.3 + radius[i]),
                                                   wp.quat_identity()))
        if i < 2:
            builder.add_shape_sphere(body, radius=float(radius[i]))
        else:
            builder.add_shape_capsule(body, radius=float(radius[i]), half_height=0.1,
                                      xform=wp.transform(wp.vec3(0.0, 0.0, 0.0), lying))
    q = run_solver(builder, steps, dt, use_mujoco_cpu, device).body_q.numpy()
    under = scanner.heights_at(torch.from_numpy(q[:, :2].copy())).numpy()
    start = starts_xy + np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 0.5], [0.0, 0.5]])
    return q[:, 2] - under - radius, np.abs(q[:, :2] - start).max(axis=1)


def test_feet_rest_on_heightfield_c_mujoco(terrain):
    gap, drift = drop_feet(terrain, use_mujoco_cpu=True, device="cpu")
    assert np.abs(gap).max() < 0.003 and drift[[0, 2, 3]].max() < 0.05, (gap, drift)


@pytest.mark.parametrize("device", ["cpu", pytest.param("cuda:0", marks=pytest.mark.skipif(
    not wp.is_cuda_available(), reason="CUDA not available"))])
def test_feet_rest_on_heightfield_mujoco_warp(terrain, device):
    """The backend the env trains with. (A dropped 0.2 m box bounced off MuJoCo Warp's heightfield instead:
    0.12 m above its rest height 0.4 s after the drop, and 1.6 s after it sat 0.065 m too high one stair
    lower, on MuJoCo Warp's CPU path too; C MuJoCo rests it: `test_boxes_rest_on_stairs_and_slope`. The
    quadrupeds' feet are spheres; Cassie's thin sole boxes: `test_cassie_soles_rest_on_heightfield_mujoco_warp`.)"""
    gap, drift = drop_feet(terrain, use_mujoco_cpu=False, device=device)
    assert np.abs(gap).max() < 0.003 and drift[[0, 2, 3]].max() < 0.05, (gap, drift)


# Cassie's sole (tasks/robot_models/cassie.xml's foot box, half sizes 0.1 x 0.025 x 0.01 m): its bottom corners
# in the body frame, (x along the foot, y across it, z)
SOLE_HALF = (0.1, 0.025, 0.01)
SOLE_CORNERS = np.array([[sx * SOLE_HALF[0], sy * SOLE_HALF[1], -SOLE_HALF[2]] for sx in (1, -1) for sy in (1, -1)])


def drop_soles(terrain: Terrain, use_mujoco_cpu: bool, device: str, steps: int = 300, dt: float = 0.004):
    """Two Cassie soles (the foot box on a free body with the mass and inertia of Cassie's toe, 0.1498 kg) dropped
    0.3 m: one lying along a stair tread (the tread is 0.2 m wide, so the foot runs along it), one pointing up the
    slope. Returns each bottom corner's height above the terrain under it (2, 4) and the bodies' xy drift (2,)."""
    scanner = HeightScanner(terrain, 1, "cpu")
    starts_xy = np.array([[4.0 + 1.1, 4.0 + 2.0], [4.0 + 0.7, 2.0]])
    ground = scanner.heights_at(torch.from_numpy(starts_xy.astype(np.float32))).numpy()
    builder = newton.ModelBuilder()
    add_terrain_to_builder(builder, terrain if device == "cpu" else Terrain(terrain.cfg, device=device), friction=1.0)
    no_mass = newton.ModelBuilder.ShapeConfig(density=0.0)
    toe_inertia = wp.mat33(np.diag([3.62017e-05, 0.000504327, 0.000530542]))
    yaws = (0.5 * np.pi, 0.0)
    for (x, y), z, yaw in zip(starts_xy, ground, yaws):
        rot = wp.quat_from_axis_angle(wp.vec3(0.0, 0.0, 1.0), float(yaw))
        start = wp.transform(wp.vec3(x, y, z + 0.3 + SOLE_HALF[2]), rot)
        body = builder.add_body(xform=start, mass=0.1498, inertia=toe_inertia)
        builder.add_shape_box(body, hx=SOLE_HALF[0], hy=SOLE_HALF[1], hz=SOLE_HALF[2], cfg=no_mass)
    q = run_solver(builder, steps, dt, use_mujoco_cpu, device).body_q.numpy()
    corners = np.array([[wp.transform_point(wp.transform(wp.vec3(*q[i, :3]), wp.quat(*q[i, 3:])), wp.vec3(*c))
                         for c in SOLE_CORNERS] for i in range(len(q))])
    under = scanner.heights_at(torch.from_numpy(corners[..., :2].reshape(-1, 2).astype(np.float32))).numpy()
    gap = corners[..., 2] - under.reshape(corners.shape[:2])
    return gap, np.abs(q[:, :2] - starts_xy).max(axis=1)


@pytest.mark.parametrize("device", ["cpu", pytest.param("cuda:0", marks=pytest.mark.skipif(
    not wp.is_cuda_available(), reason="CUDA not available"))])
def test_cassie_soles_rest_on_heightfield_mujoco_warp(terrain, device):
    """Cassie's thin sole boxes bounce on MuJoCo Warp's heightfield like the 0.2 m cube (30 mm off 0.4 s after a
    0.3 m drop) but, unlike it, lie flat on a stair tread and on the slope within 1.2 s (every bottom corner at the
    terrain height; on the slope the corners straddle the sampled surface by a fraction of a mm)."""
    gap, drift = drop_soles(terrain, use_mujoco_cpu=False, device=device)
    assert np.abs(gap).max() < 0.002 and drift.max() < 0.05, (gap, drift)
