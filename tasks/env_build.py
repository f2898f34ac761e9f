"""The parts of `LocomotionEnv`'s construction that do not need the env: terrain and env origins, the
per-env domain randomisation written into the Newton model, and the MuJoCo solver with its contact source.

Kept apart from `tasks/env.py` so the env module holds the step loop and its buffers.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
import torch
import warp as wp

import newton

from .config import LocomotionCfg
from .robots import RobotInfo
from .shared_world_solver import SharedWorldSolverMuJoCo


def constraint_rows(cone: str, nconmax: int, dofs: int, condim: int = 3) -> int:
    """Constraint rows per env that hold every contact slot and a limit on every joint.

    MuJoCo Warp's own guess without a heightfield is 64 rows, 16 pyramidal contacts: a humanoid's two
    box feet and a joint limit overflow it, and the dropped rows let bodies sink into the ground."""
    per_contact = condim if cone == "elliptic" else 2 * (condim - 1)
    return per_contact * nconmax + dofs


@dataclass
class GroundSetup:
    """Where the envs stand: the curriculum heightfield (with its curriculum and height scanner) or a plane."""

    origins: torch.Tensor  # (N, 3) env origins
    xy_range: float  # random xy offset of a reset around its origin
    terrain: object = None  # warp_terrain.Terrain, None on a plane
    curriculum: object = None  # warp_terrain.TerrainCurriculum
    scanner: object = None  # warp_terrain.HeightScanner, None without a height scan


def build_ground(cfg: LocomotionCfg, n: int, wp_device, torch_device: torch.device) -> GroundSetup:
    """The curriculum terrain and its per-env origins, or a grid of origins `cfg.sim.env_spacing` apart."""
    if cfg.terrain.mesh_type != "heightfield":
        s = cfg.sim.env_spacing
        cols = max(1, int(math.floor(math.sqrt(n))))
        idx = np.arange(n)
        origins = np.zeros((n, 3), np.float32)
        origins[:, 0] = s * (idx // cols)
        origins[:, 1] = s * (idx % cols)
        return GroundSetup(torch.from_numpy(origins).to(torch_device), xy_range=0.0)  # legged_gym: no offset
    from warp_terrain import HeightScanner, Terrain, TerrainCurriculum  # noqa: PLC0415
    from warp_terrain import TerrainCfg as WTCfg  # noqa: PLC0415

    tcfg = WTCfg(
        mesh_type="heightfield",
        num_rows=cfg.terrain.num_rows,
        num_cols=cfg.terrain.num_cols,
        curriculum=cfg.terrain.curriculum,
        seed=cfg.env.seed,
        **cfg.terrain.params,
    )
    terrain = Terrain(tcfg, device=wp_device)
    curriculum = TerrainCurriculum(
        terrain,
        n,
        device=torch_device,
        curriculum=cfg.terrain.curriculum,
        max_init_level=cfg.terrain.max_init_terrain_level,
        seed=cfg.env.seed,
    )
    scanner = None
    if cfg.terrain.measure_heights:
        o = cfg.observations
        scanner = HeightScanner(terrain, n, device=str(torch_device), x_points=o.height_points_x,
                                y_points=o.height_points_y)
    return GroundSetup(curriculum.env_origins, cfg.init_state.xy_offset_range, terrain, curriculum, scanner)


def randomize_domain(model, cfg: LocomotionCfg, info: RobotInfo, n: int, robot_shape_count: int, seed: int):
    """Draw each env's friction, added base mass and motor strengths (once, at creation, like legged_gym),
    write the first two into `model`, and return the three as Warp arrays ((N,), (N,), (N, actions))."""
    rng = np.random.default_rng(seed)
    dr = cfg.domain_rand
    friction = np.full(n, cfg.terrain.friction, np.float32)
    if dr.randomize_friction:
        friction = rng.uniform(*dr.friction_range, size=n).astype(np.float32)
    added_mass = np.zeros(n, np.float32)
    if dr.randomize_base_mass:
        added_mass = rng.uniform(*dr.added_mass_range, size=n).astype(np.float32)
    mu = model.shape_material_mu.numpy()
    mu[:robot_shape_count] = np.repeat(friction, info.shapes_per_env)
    model.shape_material_mu.assign(mu)
    # MuJoCo combines geom frictions by max; priority makes the robot's own friction apply
    prio = getattr(getattr(model, "mujoco", None), "geom_priority", None)
    if prio is not None:
        pr = prio.numpy()
        pr[:robot_shape_count] = 1
        prio.assign(pr)
    if dr.randomize_base_mass:
        mass = model.body_mass.numpy()
        base_ids = np.arange(n) * info.bodies_per_env + info.base_body
        mass[base_ids] += added_mass
        model.body_mass.assign(mass)
        inv = model.body_inv_mass.numpy()
        inv[base_ids] = 1.0 / mass[base_ids]
        model.body_inv_mass.assign(inv)
    strength = np.ones((n, info.num_actions), np.float32)
    if dr.randomize_motor_strength:  # drawn last: the other draws stay those of a run without it
        strength = rng.uniform(*dr.motor_strength_range, size=strength.shape).astype(np.float32)
    return wp.array(friction, dtype=float), wp.array(added_mass, dtype=float), wp.array(strength, dtype=float)


def uses_newton_contacts(cfg: LocomotionCfg, backend: str, has_terrain: bool) -> bool:
    """Whether Newton's collision pipeline supplies the solver's contacts (`sim.contacts`; "auto": Newton's on
    MuJoCo Warp with a heightfield)."""
    contacts = cfg.sim.contacts
    if contacts == "auto":
        contacts = "newton" if backend == "warp" and has_terrain else "mujoco"
    if contacts == "newton" and backend != "warp":
        raise ValueError("sim.contacts='newton' needs the MuJoCo Warp backend (sim.backend 'warp' or 'auto' on CUDA)")
    if cfg.sim.analytic_sphere_contacts is True and not (contacts == "newton" and has_terrain):
        raise ValueError("sim.analytic_sphere_contacts needs a heightfield and Newton's contacts (MuJoCo Warp, "
                         f"sim.contacts 'newton' or 'auto'); here: backend {backend!r}, sim.contacts "
                         f"{cfg.sim.contacts!r}, {'a heightfield' if has_terrain else 'a plane'}")
    return contacts == "newton"


def uses_analytic_sphere_contacts(cfg: LocomotionCfg, backend: str, has_terrain: bool) -> bool:
    """Whether the spheres' heightfield contacts are written in closed form (`sim.analytic_sphere_contacts`;
    None: wherever Newton's pipeline meets a heightfield; True where it cannot is an error)."""
    possible = uses_newton_contacts(cfg, backend, has_terrain) and has_terrain
    return possible and cfg.sim.analytic_sphere_contacts is not False


def build_solver(model, cfg: LocomotionCfg, backend: str, separate_worlds: bool, n: int, has_terrain: bool):
    """The MuJoCo solver (MuJoCo Warp, or C MuJoCo on one shared world) and whether Newton's collision
    pipeline supplies its contacts (`sim.contacts`; "auto": Newton's on MuJoCo Warp with a heightfield)."""
    sim = cfg.sim
    newton_contacts = uses_newton_contacts(cfg, backend, has_terrain)
    per_world = 1 if separate_worlds else n
    kwargs = dict(
        use_mujoco_cpu=backend == "mujoco_cpu",
        use_mujoco_contacts=not newton_contacts,
        separate_worlds=separate_worlds,
        nconmax=sim.nconmax * per_world,
        cone=sim.cone,
    )
    njmax = sim.njmax if sim.njmax is not None else constraint_rows(sim.cone, sim.nconmax, model.joint_dof_count // n)
    kwargs["njmax"] = njmax * per_world
    if sim.iterations is not None:
        kwargs["iterations"] = sim.iterations
    if sim.ls_iterations is not None:
        kwargs["ls_iterations"] = sim.ls_iterations
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*nconmax.*")
        warnings.filterwarnings("ignore", message=".*njmax.*")
        solver_cls = newton.solvers.SolverMuJoCo if separate_worlds else SharedWorldSolverMuJoCo
        solver = solver_cls(model, **kwargs)
    solver.notify_model_changed(newton.ModelFlags.SHAPE_PROPERTIES | newton.ModelFlags.BODY_INERTIAL_PROPERTIES)
    return solver, newton_contacts
