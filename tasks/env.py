"""`LocomotionEnv`: N legged robots on Newton + SolverMuJoCo behind rsl-rl's `VecEnv` interface.

One policy step:
  actions -> PD torques into Control.joint_f -> `decimation` solver steps (a CUDA graph on the
  GPU) -> contact forces -> root state -> terminations -> rewards -> curriculum + reset of done
  envs -> commands -> height scan -> observations.
All of it is Warp kernels and torch ops on device buffers; nothing is copied to the host and
nothing synchronises. Observation, reward and done tensors are torch views of Warp arrays.

Observation buffers are double-buffered: the TensorDict returned by step k stays valid while step
k + 1 runs (rsl-rl's PPO keeps the previous observations until the next transition is stored)
and is overwritten by step k + 2.

Warp kernels run on Warp's (blocking) stream of the device, which orders itself with PyTorch's
default stream; torch work on a non-default torch stream must synchronise with it explicitly.

Terminations: contact (> 1 N) on the termination bodies, the optional state rules of
`cfg.termination` (|v|, |omega|, tilt, base height above ground; all off by default), time-out.
`cfg.observations.layout` picks the observation kernel ("legged_gym" or "pbrs_humanoid", see
`tasks/observations.py`).

Non-finite actions are replaced by 0 (i.e. the default joint angles); their count is logged as
`Metrics/nan_action_entries`. An env whose state turns non-finite is reset in the same step, gets
reward 0, is reported done (not a time-out), and is counted in `Metrics/nonfinite_resets`.
"""

from __future__ import annotations

import math
import time

import numpy as np
import torch
import warp as wp
from tensordict import TensorDict

import newton
from newton.sensors import SensorContact

from . import commands as cmd_mod
from . import observations as obs_mod
from . import rewards as rew_mod
from .config import LocomotionCfg
from .direction_tracking import direction_tracking
from .env_build import build_ground, build_solver, randomize_domain, uses_analytic_sphere_contacts
from .env_kernels import (
    pd_torque_kernel,
    process_actions_kernel,
    push_kernel,
    reset_kernel,
    root_state_kernel,
    termination_kernel,
)
from .robots import RobotInfo, build_robot

MAX_ABS_STATE = 1.0e4  # states beyond this (m, m/s, rad/s) count as diverged


def default_device() -> str:
    return "cuda:0" if wp.is_cuda_available() else "cpu"


def _seed_mix(seed: int, stream: int, counter: int) -> int:
    # distinct, reproducible int32 seeds per (seed, random stream, step)
    return (seed * 1_000_003 + stream * 7_919 + counter * 104_729) & 0x7FFFFFFF


class LocomotionEnv:
    """Vectorised locomotion task; implements rsl_rl.env.VecEnv (duck-typed, see `tasks/__init__.py`)."""

    # random streams
    _S_NOISE, _S_RESET, _S_CMD, _S_PUSH = 1, 2, 3, 4

    def __init__(self, cfg: LocomotionCfg, device: str | None = None):
        self.cfg = cfg
        dev = wp.get_device(str(device) if device is not None else default_device())
        self.wp_device = dev
        self.device = str(dev) if dev.is_cuda else "cpu"
        self.torch_device = torch.device(self.device)
        self.num_envs = n = cfg.env.num_envs
        self.dt = cfg.policy_dt
        self.sim_dt = cfg.sim.dt
        self.decimation = cfg.sim.decimation
        self.max_episode_length = int(math.ceil(cfg.env.episode_length_s / self.dt))
        self.seed = int(cfg.env.seed)
        self._counter = 0
        self.common_step_counter = 0
        self.profile = False  # set True to synchronise and time the phases (benchmark only)
        self.timers: dict[str, float] = {"physics": 0.0, "observations": 0.0, "rewards": 0.0, "resets": 0.0}

        backend = cfg.sim.backend
        if backend == "auto":
            backend = "warp" if dev.is_cuda else "mujoco_cpu"
        if backend == "mujoco_cpu" and dev.is_cuda:
            raise ValueError("sim.backend='mujoco_cpu' needs device='cpu'")
        self.backend = backend

        with wp.ScopedDevice(dev):
            self._build(cfg)
            self._allocate(cfg)
            self._setup_physics_graph()
            self.reset()

    # ---------------------------------------------------------------- construction
    def _build(self, cfg: LocomotionCfg) -> None:
        n = self.num_envs
        robot_builder, info = build_robot(cfg)
        self.robot: RobotInfo = info
        self.num_actions = info.num_actions
        self.body_names = list(info.body_names)

        # terrain and env origins
        setup = build_ground(cfg, n, self.wp_device, self.torch_device)
        self.terrain, self.curriculum, self.scanner = setup.terrain, setup.curriculum, setup.scanner
        self.env_origins = origins = setup.origins
        self.xy_range = setup.xy_range
        self.num_heights = self.scanner.num_points if self.scanner is not None else 0

        # replicate; one world per env on MuJoCo Warp, one shared world for C MuJoCo
        separate = self.backend == "warp"
        builder = newton.ModelBuilder(gravity=(0.0, 0.0, cfg.sim.gravity))
        newton.solvers.SolverMuJoCo.register_custom_attributes(builder)
        builder.rigid_gap = cfg.sim.contact_gap
        org = origins.detach().cpu().numpy()
        p0 = cfg.init_state.pos
        xforms = [wp.transform(wp.vec3(*(org[e] + np.asarray(p0))), wp.quat(*cfg.init_state.rot)) for e in range(n)]
        builder.replicate(robot_builder, n, separate_worlds=separate, xforms=xforms)
        if not separate:
            # envs share one world: robot shapes get the same negative group, which collides with
            # the ground (-1) but not with itself, so robots of different envs pass through each
            # other (this also turns robot self-collisions off on this backend)
            for s_ in range(builder.shape_count):
                if builder.shape_collision_group[s_] != 0:
                    builder.shape_collision_group[s_] = -2
        self._robot_shape_count = builder.shape_count
        if self.terrain is not None:
            from warp_terrain import add_terrain_to_builder  # noqa: PLC0415

            ground = add_terrain_to_builder(builder, self.terrain, friction=cfg.terrain.friction)
        else:
            cfg_ground = newton.ModelBuilder.ShapeConfig()
            cfg_ground.mu = cfg.terrain.friction
            ground = builder.add_ground_plane(cfg=cfg_ground, label="ground")
        builder.shape_collision_group[ground] = -1  # the ground collides with every env's group
        spheres = []
        if uses_analytic_sphere_contacts(cfg, self.backend, self.terrain is not None):
            from warp_terrain.sphere_contacts import filter_sphere_pairs  # noqa: PLC0415

            spheres = filter_sphere_pairs(builder, ground)  # out of Newton's pipeline: written in closed form
        self.model = model = builder.finalize(device=self.wp_device)
        if model.joint_coord_count != n * info.coords_per_env or model.body_count != n * info.bodies_per_env:
            raise RuntimeError("unexpected model layout after replication")

        # domain randomisation of friction and base mass (written into the model) and motor strengths
        self.friction, self.added_mass, self.motor_strength = randomize_domain(
            model, cfg, info, n, self._robot_shape_count, self.seed)
        self.solver, self.newton_contacts = build_solver(model, cfg, self.backend, separate, n, self.terrain is not None)
        self.state = model.state()
        self.control = model.control()
        newton.eval_fk(model, self.state.joint_q, self.state.joint_qd, self.state)

        # contact forces on [termination, penalized, feet] bodies of every env
        rows = info.termination_bodies + info.penalized_bodies + info.feet_bodies
        self.contact_rows = len(rows)
        self.n_term, self.n_pen, self.n_feet = (
            len(info.termination_bodies),
            len(info.penalized_bodies),
            len(info.feet_bodies),
        )
        sensing = [e * info.bodies_per_env + b for e in range(n) for b in rows]
        self.contact_sensor = SensorContact(model, sensing_bodies=sensing, request_contact_attributes=False)
        if self.newton_contacts:
            # one contact buffer of the solver's capacity (nconmax per env): the conversion keeps at most that many
            self.collision = newton.CollisionPipeline(model, rigid_contact_max=cfg.sim.nconmax * n,
                                                      reduce_contacts=cfg.sim.reduce_contacts)
            self.contacts = self.collision.contacts()
            self.sphere_contacts = None
            if spheres:
                from warp_terrain.sphere_contacts import SphereHeightfieldContacts  # noqa: PLC0415

                self.sphere_contacts = SphereHeightfieldContacts(model, ground, spheres)
        else:
            self.collision = self.sphere_contacts = None
            self.contacts = newton.Contacts(self.solver.get_max_contact_count(), 0, device=self.wp_device)
        self._cpu_diverged = False
        if self.backend == "mujoco_cpu":
            import mujoco  # noqa: PLC0415

            self._mj_badqacc = int(mujoco.mjtWarning.mjWARN_BADQACC)
            self._mj_badqacc_count = self.solver.mj_data.warning[self._mj_badqacc].number
        self.observables = self.solver.observables(
            kinds=self.contact_sensor.solver_observable_kinds, contacts=self.contacts
        )

    def _allocate(self, cfg: LocomotionCfg) -> None:
        n, a, info = self.num_envs, self.num_actions, self.robot
        f32 = float

        def arr(x, dtype=f32):
            return wp.array(np.asarray(x), dtype=dtype)

        self._q_index = arr(info.q_index, wp.int32)
        self._qd_index = arr(info.qd_index, wp.int32)
        self._default_pos = arr(info.default_dof_pos)
        self._kp, self._kd, self._effort = arr(info.kp), arr(info.kd), arr(info.effort_limit)
        self._pos_lower, self._pos_upper = arr(info.pos_lower), arr(info.pos_upper)
        r = cfg.rewards
        mid, half = 0.5 * (info.pos_lower + info.pos_upper), 0.5 * (info.pos_upper - info.pos_lower)
        self._soft_lower = arr(mid - half * r.soft_dof_pos_limit)
        self._soft_upper = arr(mid + half * r.soft_dof_pos_limit)
        self._soft_vel = arr(info.velocity_limit * r.soft_dof_vel_limit)
        self._soft_torque = arr(info.effort_limit * r.soft_torque_limit)

        z = wp.zeros
        self.actions = z((n, a), dtype=f32)
        self.last_actions = z((n, a), dtype=f32)
        self.targets = z((n, a), dtype=f32)
        self.torques = z((n, a), dtype=f32)
        self.last_qd = z((n, a), dtype=f32)
        self.base_pos = z(n, dtype=wp.vec3)
        self.base_quat = z(n, dtype=wp.quat)
        self.lin_vel_b = z(n, dtype=wp.vec3)
        self.ang_vel_b = z(n, dtype=wp.vec3)
        self.proj_gravity = z(n, dtype=wp.vec3)
        self.invalid = z(n, dtype=wp.int32)
        self.commands = z((n, 4), dtype=f32)
        self.episode_length = z(n, dtype=wp.int32)
        self.terminated = z(n, dtype=wp.int32)
        self.time_outs = z(n, dtype=f32)
        self.dones = z(n, dtype=f32)
        self.done_mask = z(n, dtype=wp.bool)
        self.world_mask = z(n + 1, dtype=wp.bool)
        self.rewards = z(n, dtype=f32)
        self.term_values = z((n, rew_mod.NUM_TERMS), dtype=f32)
        self.episode_sums = z((n, rew_mod.NUM_TERMS), dtype=f32)
        self.feet_air_time = z((n, self.n_feet), dtype=f32)
        self.last_contacts = z((n, self.n_feet), dtype=wp.int32)
        self.counts = z(3, dtype=wp.int32)
        self.nan_actions = z(1, dtype=wp.int32)
        self.ground_z = z(n, dtype=f32)
        self.pb_prev = z((n, 3), dtype=f32)  # previous PBRS potentials: orientation, base height, joint reg
        self.pb_valid = z(n, dtype=wp.int32)  # 0 right after a reset: pb_prev is stale
        self._empty_heights = z((n, 0), dtype=f32)
        self._env_origins_wp = wp.from_torch(self.env_origins.contiguous(), dtype=wp.vec3)

        weights = np.array([getattr(r, t) for t in rew_mod.REWARD_TERMS], np.float32) * self.dt
        self.reward_weights = arr(weights)
        self._reward_weights_host = weights
        self.reward_names = [t for t, w in zip(rew_mod.REWARD_TERMS, weights, strict=True) if w != 0.0]
        self._reward_cols = [i for i, w in enumerate(weights) if w != 0.0]
        # Tracking/ by command direction (tasks/direction_tracking.py): the tracking terms' columns and weights
        lin, ang = (rew_mod.REWARD_TERMS.index(k) for k in ("tracking_lin_vel", "tracking_ang_vel"))
        cols = ([lin] + ([ang] if weights[ang] != 0.0 else [])) if weights[lin] != 0.0 else []
        self._tracking_cols = torch.tensor(cols, dtype=torch.int64, device=self.torch_device) if cols else None
        self._tracking_scales = torch.tensor(weights[cols], device=self.torch_device) if cols else None

        layout = cfg.observations.layout
        if layout == "pbrs_humanoid" and self.num_heights:
            raise ValueError("observations.layout='pbrs_humanoid' has no height scan: "
                             "set terrain.measure_heights=False")
        widths = obs_mod.policy_layout(a, self.num_heights, layout, self.n_feet, cfg.observations.gait_clock)
        self.num_obs = obs_dim = sum(w for _, w in widths)
        self.num_privileged_obs = obs_dim + (2 + self.n_feet if cfg.observations.privileged else 0)
        self._noise_vec = arr(obs_mod.noise_vector(cfg, a, self.num_heights, self.n_feet))
        self._obs = [z((n, self.num_obs), dtype=f32) for _ in range(2)]
        self._critic = [z((n, self.num_privileged_obs), dtype=f32) for _ in range(2)]
        groups = [{"policy": wp.to_torch(self._obs[i]), "critic": wp.to_torch(self._critic[i])} for i in range(2)]
        self._setup_rma_groups(cfg, groups)
        self._obs_dicts = [TensorDict(g, batch_size=[n], device=self.torch_device) for g in groups]
        self._obs_slot = 0

        # torch views (zero-copy)
        t = wp.to_torch
        self.rew_buf = t(self.rewards)
        self.reset_buf = t(self.dones)
        self.time_out_buf = t(self.time_outs)
        self._episode_length_t = t(self.episode_length)
        self.commands_t = t(self.commands)
        self.base_pos_t = t(self.base_pos)
        self.base_quat_t = t(self.base_quat)
        self._episode_sums_t = t(self.episode_sums)
        self._term_values_t = t(self.term_values)
        self._counts_t = t(self.counts)
        self._nan_actions_t = t(self.nan_actions)
        self._ground_z_t = t(self.ground_z)
        # NaN until a whole episode has ended (the trainer logs nothing for them until then)
        self._ep_means = torch.full((len(self._reward_cols),), float("nan"), device=self.torch_device)
        # 1 where the running episode began from a shifted step counter (init_at_random_ep_len): its sums
        # cover part of an episode, so it is left out of the logged episode means
        self._partial_episode = torch.zeros(n, device=self.torch_device)
        self._partial_ended = torch.zeros(n, device=self.torch_device)  # ended this step, begun part-way
        self._ep_means_cols = torch.tensor(self._reward_cols, device=self.torch_device, dtype=torch.long)
        self.extras: dict = {}
        # callables run every step after terminations and rewards, before the done envs are reset
        self.pre_reset_hooks: list = []

    def _setup_rma_groups(self, cfg: LocomotionCfg, groups: list[dict]) -> None:
        """The optional RMA groups (`observations.env_factors`, `observations.history_length`) of both slots."""
        o, n = cfg.observations, self.num_envs
        t = wp.to_torch
        # friction, added base mass, motor strengths: fixed per env from creation on
        self.env_factors_t = torch.cat([t(self.friction)[:, None], t(self.added_mass)[:, None],
                                        t(self.motor_strength)], dim=1)
        self.num_env_factors = self.env_factors_t.shape[1]
        self.history_width = self.num_obs - self.num_heights  # the policy row without its height scan
        self._history = None
        if o.env_factors:
            for g in groups:
                g["env_factors"] = self.env_factors_t
        if o.history_length > 0:
            self._history = [torch.zeros(n, o.history_length, self.history_width, device=self.torch_device)
                             for _ in range(2)]
            self._done_mask_t = t(self.done_mask)
            for g, h in zip(groups, self._history, strict=True):
                g["history"] = h.view(n, -1)

    def _update_history(self) -> None:
        """Shift the new slot's history by one row and append the current proprioceptive row; envs reset this
        step (and every env after `reset()`) start a history filled with their first row. On the device."""
        new, old = self._history[self._obs_slot], self._history[self._obs_slot ^ 1]
        row = wp.to_torch(self._obs[self._obs_slot])[:, None, : self.history_width]
        torch.cat([old[:, 1:], row], dim=1, out=new)
        torch.where(self._done_mask_t[:, None, None], row, new, out=new)  # in place: no (N, H, D) temporary

    def _setup_physics_graph(self) -> None:
        self._graph = None
        dev = self.wp_device
        if not (dev.is_cuda and self.cfg.sim.use_cuda_graph and dev.is_mempool_enabled):
            return
        q0 = wp.clone(self.state.joint_q)
        qd0 = wp.clone(self.state.joint_qd)
        self._physics()  # warm-up: lets the solver allocate its lazy buffers before capture
        with wp.ScopedCapture(device=dev) as capture:
            self._physics()
        self._graph = capture.graph
        wp.copy(self.state.joint_q, q0)
        wp.copy(self.state.joint_qd, qd0)

    # ---------------------------------------------------------------- rsl-rl VecEnv
    @property
    def episode_length_buf(self) -> torch.Tensor:
        """Steps since each env's last reset, (N,) int32, a view of the device buffer."""
        return self._episode_length_t

    @episode_length_buf.setter
    def episode_length_buf(self, value: torch.Tensor) -> None:
        # rsl-rl assigns a new tensor (random initial episode lengths); copy into the shared buffer
        self._episode_length_t.copy_(torch.as_tensor(value, device=self.torch_device))
        self._partial_episode.copy_(self._episode_length_t > 0)

    def get_observations(self) -> TensorDict:
        return self._obs_dicts[self._obs_slot]

    @property
    def body_q(self) -> torch.Tensor:
        """World transforms of every body, (N, bodies_per_env, 7) [px, py, pz, qx, qy, qz, qw], a view."""
        return wp.to_torch(self.state.body_q).view(self.num_envs, self.robot.bodies_per_env, 7)

    @property
    def joint_q(self) -> torch.Tensor:
        """Joint coordinates (N, coords_per_env): free-joint pose (7) then actuated joints; a view."""
        return wp.to_torch(self.state.joint_q).view(self.num_envs, self.robot.coords_per_env)

    @property
    def joint_qd(self) -> torch.Tensor:
        return wp.to_torch(self.state.joint_qd).view(self.num_envs, self.robot.dofs_per_env)

    def _check_actions(self, actions) -> torch.Tensor:
        if not isinstance(actions, torch.Tensor):
            raise TypeError(f"actions must be a torch.Tensor, got {type(actions).__name__}")
        if actions.dtype != torch.float32:
            raise TypeError(f"actions must be float32, got {actions.dtype}")
        if tuple(actions.shape) != (self.num_envs, self.num_actions):
            raise ValueError(
                f"actions must have shape ({self.num_envs}, {self.num_actions}), got {tuple(actions.shape)}"
            )
        if actions.device != self.torch_device:
            actions = actions.to(self.torch_device)
        return actions.detach().contiguous()

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        actions = self._check_actions(actions)
        with wp.ScopedDevice(self.wp_device):
            self._tic()
            wp.launch(
                process_actions_kernel,
                dim=(self.num_envs, self.num_actions),
                inputs=[
                    wp.from_torch(actions, return_ctype=True),
                    self.cfg.control.clip_actions,
                    self.cfg.control.action_scale,
                    self._default_pos,
                ],
                outputs=[self.actions, self.targets, self.nan_actions],
            )
            if self._graph is not None:
                wp.capture_launch(self._graph)
            else:
                self._physics()
            self._toc("physics")
            self._post_physics()
        return self.get_observations(), self.rew_buf, self.reset_buf, self.extras

    def state_dict(self) -> dict:
        """What a checkpoint keeps of the env beyond its config: the terrain curriculum's levels (empty on a
        plane). The rest (robot states, commands, episode counters) restarts on resume like a fresh run's."""
        return {"curriculum": self.curriculum.state_dict()} if self.curriculum is not None else {}

    def load_state_dict(self, state: dict) -> None:
        """Restore `state_dict()` and reset every env, so that each robot starts from its restored
        level's origin (the curriculum measures the distance walked from there)."""
        if "curriculum" in state:
            if self.curriculum is None:
                raise ValueError("the env state holds terrain-curriculum levels, but this env has no curriculum "
                                 "(a plane task?)")
            self.curriculum.load_state_dict(state["curriculum"])
        self.reset()

    def reset(self) -> tuple[TensorDict, dict]:
        """Reset all envs (also done at construction). Restarts the random streams, so the same seed
        and the same actions give the same trajectory after every reset()."""
        self._counter = 0
        self.common_step_counter = 0
        with wp.ScopedDevice(self.wp_device):
            self.solver.reset(self.state, flags=0)  # clear MuJoCo's warm start of every world
            self.done_mask.fill_(True)
            self.world_mask.fill_(True)
            self.reset_buf.fill_(1.0)
            self._partial_episode.zero_()
            self._partial_ended.zero_()
            self.invalid.zero_()
            self._reset_done(first=True)
            self._refresh_root_state()
            self._update_commands()
            self._compute_observations()
            self.reset_buf.zero_()
            self.time_out_buf.zero_()
        self.extras = {"time_outs": self.time_out_buf, "log": {}}
        return self.get_observations(), self.extras

    def refresh(self) -> TensorDict:
        """Recompute root state and observations from the current Newton state (after editing
        `joint_q` / `joint_qd` / `commands_t` by hand); steps no physics. Returns the observations."""
        with wp.ScopedDevice(self.wp_device):
            newton.eval_fk(self.model, self.state.joint_q, self.state.joint_qd, self.state)
            self._refresh_root_state()
            self._compute_observations()
        return self.get_observations()

    # ---------------------------------------------------------------- phases
    def detect_contacts(self, state) -> None:
        """Newton's contact detection into `self.contacts`, then the spheres' closed-form heightfield contacts."""
        self.collision.collide(state, self.contacts)
        if self.sphere_contacts is not None:
            self.sphere_contacts.append(state, self.contacts)

    def _physics(self) -> None:
        """`decimation` PD + solver steps; the last one exports contacts and updates the contact sensor."""
        n, a, info = self.num_envs, self.num_actions, self.robot
        for i in range(self.decimation):
            wp.launch(
                pd_torque_kernel,
                dim=(n, a),
                inputs=[
                    self.state.joint_q,
                    self.state.joint_qd,
                    self.targets,
                    self._q_index,
                    self._qd_index,
                    info.coords_per_env,
                    info.dofs_per_env,
                    self._kp,
                    self._kd,
                    self.motor_strength,
                    self._effort,
                ],
                outputs=[self.control.joint_f, self.torques],
            )
            last = i == self.decimation - 1
            if self.collision is not None:  # Newton's contacts feed every substep
                self.detect_contacts(self.state)
            self.solver.step(
                self.state,
                self.state,
                self.control,
                self.contacts if last or self.collision is not None else None,
                self.sim_dt,
                observables=self.observables if last else None,
            )
        self.contact_sensor.update(self.state, self.contacts, observables=self.observables)
        if self.backend == "mujoco_cpu":
            # C MuJoCo answers a diverged step by resetting its whole MjData, i.e. every env of the
            # shared world; flag them all so they are reset and counted like non-finite states
            warn = self.solver.mj_data.warning[self._mj_badqacc].number
            self._cpu_diverged = warn != self._mj_badqacc_count
            self._mj_badqacc_count = warn

    def _refresh_root_state(self) -> None:
        info = self.robot
        wp.launch(
            root_state_kernel,
            dim=self.num_envs,
            inputs=[self.state.joint_q, self.state.joint_qd, info.coords_per_env, info.dofs_per_env, MAX_ABS_STATE],
            outputs=[self.base_pos, self.base_quat, self.lin_vel_b, self.ang_vel_b, self.proj_gravity, self.invalid],
        )

    def unweighted_term(self, name: str) -> torch.Tensor:
        """(num_envs,) this step's value of reward term `name` before its weight and dt (tracking_lin_vel: in
        [0, 1], as the reward computes it); ValueError for a term the task does not compute (weight 0)."""
        col = rew_mod.REWARD_TERMS.index(name)
        weight = float(self._reward_weights_host[col])
        if weight == 0.0:
            raise ValueError(f"reward term {name!r} has weight 0 in task {self.cfg.name!r}: it is not computed")
        return wp.to_torch(self.term_values)[:, col] / weight

    def _next_seed(self, stream: int) -> int:
        self._counter += 1
        return _seed_mix(self.seed, stream, self._counter)

    def _post_physics(self) -> None:
        self.common_step_counter += 1
        self._tic()
        self._refresh_root_state()
        if self._cpu_diverged:
            self.invalid.fill_(1)
        self._check_terminations()
        self._compute_rewards()
        self._toc("rewards")
        self._log_episodes()
        for hook in self.pre_reset_hooks:  # e.g. AMP's terminal states, read before the done envs are reset
            hook()
        self._reset_done(first=False)
        if self.cfg.domain_rand.push_robots:
            interval = max(1, int(round(self.cfg.domain_rand.push_interval_s / self.dt)))
            if self.common_step_counter % interval == 0:
                wp.launch(
                    push_kernel,
                    dim=self.num_envs,
                    inputs=[
                        self._next_seed(self._S_PUSH),
                        self.cfg.domain_rand.max_push_vel_xy,
                        self.robot.dofs_per_env,
                    ],
                    outputs=[self.state.joint_qd],
                )
        self._refresh_root_state()
        self._update_commands()
        self._toc("resets")
        self._compute_observations()
        self._toc("observations")

    def _check_terminations(self) -> None:
        """Contact, state-rule (`cfg.termination`), time-out and non-finite terminations -> dones."""
        r, tc = self.cfg.rewards, self.cfg.termination
        if self.scanner is not None and (r.base_height != 0.0 or r.base_height_pb != 0.0 or tc.min_base_height):
            heights = self.scanner.sample(self.base_pos_t, self.base_quat_t)
            torch.mean(heights, dim=1, out=self._ground_z_t)

        def rule(x):
            return float(x) if x is not None else 0.0

        wp.launch(
            termination_kernel,
            dim=self.num_envs,
            inputs=[
                self.contact_sensor.total_force,
                self.contact_rows,
                self.n_term,
                self.invalid,
                self.max_episode_length,
                self.lin_vel_b,
                self.ang_vel_b,
                self.proj_gravity,
                self.base_pos,
                self.ground_z,
                rule(tc.max_lin_vel),
                rule(tc.max_ang_vel),
                rule(tc.max_tilt),
                rule(tc.min_base_height),
            ],
            outputs=[
                self.episode_length,
                self.terminated,
                self.time_outs,
                self.dones,
                self.done_mask,
                self.world_mask,
                self.counts,
            ],
        )

    def _compute_rewards(self) -> None:
        info, r = self.robot, self.cfg.rewards
        wp.launch(
            rew_mod.reward_kernel,
            dim=self.num_envs,
            inputs=[
                self.reward_weights,
                self.lin_vel_b,
                self.ang_vel_b,
                self.proj_gravity,
                self.base_pos,
                self.ground_z,
                self.commands,
                self.state.joint_q,
                self.state.joint_qd,
                self._q_index,
                self._qd_index,
                info.coords_per_env,
                info.dofs_per_env,
                self._default_pos,
                self._soft_lower,
                self._soft_upper,
                self._soft_vel,
                self._soft_torque,
                self.torques,
                self.actions,
                self.last_actions,
                self.last_qd,
                self.contact_sensor.total_force,
                self.contact_rows,
                self.n_term,
                self.n_pen,
                self.n_feet,
                self.terminated,
                self.invalid,
                self.dones,
                self.feet_air_time,
                self.last_contacts,
                r.tracking_sigma,
                int(r.tracking_lin_vel_normalized),
                r.base_height_target,
                r.max_contact_force,
                r.feet_air_time_target,
                r.pbrs_sigma,
                r.pbrs_base_height_scale,
                self.dt,
                int(r.only_positive_rewards),
            ],
            outputs=[self.rewards, self.term_values, self.episode_sums, self.pb_prev, self.pb_valid],
        )

    def _log_episodes(self) -> None:
        """extras["log"]: per-term mean episode sums (per second) of the episodes that ended; device tensors.
        Episodes that began from a shifted step counter (`episode_length_buf` set from outside) are left out;
        extras["whole_episodes"] (N,) marks the envs whose episode ended whole this step."""
        done = self.reset_buf * (1.0 - self._partial_episode)
        self._partial_ended.copy_(self.reset_buf * self._partial_episode)
        self._partial_episode *= 1.0 - self.reset_buf
        count = done.sum()
        if self._reward_cols:
            sums = done @ self._episode_sums_t.index_select(1, self._ep_means_cols)
            means = sums / (count.clamp(min=1.0) * self.cfg.env.episode_length_s)
            # keep the last value while no episode ends, so the logged mean is not biased towards 0
            self._ep_means = torch.where(count > 0, means, self._ep_means)
        log = {f"Episode_Reward/{name}": v for name, v in zip(self.reward_names, self._ep_means.unbind(), strict=True)}
        counts = self._counts_t.to(torch.float32)
        log["Episode_Termination/base_contact"] = counts[0]  # also counts the cfg.termination state rules
        log["Episode_Termination/time_out"] = counts[1]
        log["Metrics/nonfinite_resets"] = counts[2]
        log["Metrics/nan_action_entries"] = self._nan_actions_t[0].to(torch.float32)
        if self.curriculum is not None:
            log["Curriculum/terrain_level"] = self.curriculum.mean_level()
        if self._tracking_scales is not None:
            terms = self._term_values_t.index_select(1, self._tracking_cols) / self._tracking_scales
            ang = terms[:, 1] if terms.shape[1] > 1 else None
            log.update(direction_tracking(self.commands_t, terms[:, 0], ang))
        self.counts.zero_()
        self.nan_actions.zero_()
        self.extras = {"time_outs": self.time_out_buf if self.cfg.env.send_timeouts else None, "log": log,
                       "whole_episodes": done}
        if self.extras["time_outs"] is None:
            del self.extras["time_outs"]

    def _reset_done(self, first: bool) -> None:
        """Reset the envs flagged in done_mask, on the device (no index lists, no host sync)."""
        info, init = self.robot, self.cfg.init_state
        if self.curriculum is not None and not first:
            self._update_curriculum()
        wp.launch(
            reset_kernel,
            dim=self.num_envs,
            inputs=[
                self.done_mask,
                self._next_seed(self._S_RESET),
                self._env_origins_wp,
                wp.vec3(*init.pos),
                wp.quat(*init.rot),
                float(self.xy_range),
                init.base_vel_range,
                init.joint_pos_scale_range[0],
                init.joint_pos_scale_range[1],
                self._default_pos,
                self._pos_lower,
                self._pos_upper,
                self._q_index,
                info.coords_per_env,
                info.dofs_per_env,
            ],
            outputs=[
                self.state.joint_q,
                self.state.joint_qd,
                self.control.joint_f,
                self.last_actions,
                self.last_qd,
                self.feet_air_time,
                self.last_contacts,
                self.episode_length,
                self.episode_sums,
                self.pb_valid,
            ],
        )
        newton.eval_fk(self.model, self.state.joint_q, self.state.joint_qd, self.state, mask=self.done_mask)
        if self.backend == "warp":
            # clear MuJoCo's warm start etc. of the reset worlds; flags=0 leaves our joint state alone
            self.solver.reset(self.state, world_mask=self.world_mask, flags=0)

    def hold_terrain_level(self, level: int) -> None:
        """Every robot on terrain level `level` from now on: all envs reset onto its tiles, and the curriculum
        no longer moves them (replays at one difficulty; legged_gym's play instead draws the levels)."""
        if self.curriculum is None:
            raise ValueError(f"a terrain level needs a rough-terrain task; {self.cfg.name!r} runs on a plane")
        self.curriculum.hold(level)
        self.reset()

    def _update_curriculum(self) -> None:
        cur = self.curriculum
        if cur.held:
            return
        done = self.reset_buf > 0
        dist = torch.linalg.vector_norm(self.base_pos_t[:, :2] - self.env_origins[:, :2], dim=1)
        cmd_dist = torch.linalg.vector_norm(self.commands_t[:, :2], dim=1) * self.cfg.env.episode_length_s
        # an episode begun part-way (init_at_random_ep_len, so every env's first one after a resume) that
        # times out ran for less than episode_length_s: judged against a whole episode's distance it would
        # send nearly every robot down a level at each resume; it may still go up (or down on a fall)
        short = (self._partial_ended > 0) & (self.time_out_buf > 0)
        cmd_dist = torch.where(short, torch.zeros_like(cmd_dist), cmd_dist)
        if cur.curriculum:
            # all envs at once; envs not done get distances that leave their level unchanged
            zero = torch.zeros_like(dist)
            cur.update(self._all_ids(), torch.where(done, dist, zero), torch.where(done, cmd_dist, zero))
        else:
            level = torch.randint(0, cur.num_levels, done.shape, generator=cur.generator, device=cur.device)
            cur.levels.copy_(torch.where(done, level, cur.levels))
            cur.env_origins.copy_(cur.tile_origins[cur.levels, cur.types])

    def _all_ids(self) -> torch.Tensor:
        if not hasattr(self, "_all_ids_t"):
            self._all_ids_t = torch.arange(self.num_envs, device=self.torch_device)
        return self._all_ids_t

    def _update_commands(self) -> None:
        """Resample commands of envs in done_mask or at the resampling period; heading -> yaw rate."""
        c = self.cfg.commands
        rng = c.ranges
        resample_steps = max(1, int(round(c.resampling_time / self.dt)))
        wp.launch(
            cmd_mod.command_kernel,
            dim=self.num_envs,
            inputs=[
                self.done_mask,
                self.episode_length,
                resample_steps,
                self.base_quat,
                wp.vec2(*rng.lin_vel_x),
                wp.vec2(*rng.lin_vel_y),
                wp.vec2(*rng.ang_vel_yaw),
                wp.vec2(*rng.heading),
                c.small_command_threshold,
                int(c.heading_command),
                c.heading_stiffness,
                self._next_seed(self._S_CMD),
            ],
            outputs=[self.commands],
        )

    def _compute_observations(self) -> None:
        self._obs_slot ^= 1
        self._write_observations()
        if self._history is not None:
            self._update_history()

    def _write_observations(self) -> None:
        """The policy and critic rows of the current slot (one kernel per layout)."""
        info, o = self.robot, self.cfg.observations
        sc = o.scales
        heights = self._empty_heights
        if self.scanner is not None:
            sampled = self.scanner.sample(self.base_pos_t, self.base_quat_t)  # same tensor every call
            if getattr(self, "_heights_src", None) is not sampled:
                self._heights_src, self._heights_wp = sampled, wp.from_torch(sampled)
            heights = self._heights_wp
        # the robot state both observation layouts start from
        state = [self.lin_vel_b, self.ang_vel_b, self.proj_gravity, self.base_pos, self.commands,
                 self.state.joint_q, self.state.joint_qd, self._q_index, self._qd_index, info.coords_per_env,
                 info.dofs_per_env]
        # and what both end with: clipping, the noisy policy copy and the critic's privileged terms
        noise_and_privileged = [o.clip_observations, self._noise_vec, self._next_seed(self._S_NOISE), self.friction,
                                self.added_mass, self.contact_sensor.total_force, self.contact_rows,
                                self.n_term + self.n_pen, self.n_feet, int(o.privileged)]
        if o.layout == "pbrs_humanoid":
            wp.launch(
                obs_mod.pbrs_observation_kernel,
                dim=self.num_envs,
                inputs=[
                    *state,
                    self.episode_length,
                    self.dt,
                    o.gait_period,
                    o.contact_schedule_eps,
                    o.base_z_scale,
                    *noise_and_privileged,
                ],
                outputs=[self._obs[self._obs_slot], self._critic[self._obs_slot]],
            )
            return
        wp.launch(
            obs_mod.observation_kernel,
            dim=self.num_envs,
            inputs=[
                *state,
                self._default_pos,
                self.actions,
                heights,
                self.num_heights,
                o.height_offset,
                self.episode_length,
                self.dt,
                o.gait_period,
                int(o.gait_clock),
                sc.lin_vel,
                sc.ang_vel,
                sc.dof_pos,
                sc.dof_vel,
                sc.height_measurements,
                *noise_and_privileged,
            ],
            outputs=[self._obs[self._obs_slot], self._critic[self._obs_slot]],
        )

    # ---------------------------------------------------------------- profiling
    def _tic(self) -> None:
        if self.profile:
            wp.synchronize_device(self.wp_device)
            self._t0 = time.perf_counter()

    def _toc(self, name: str) -> None:
        if self.profile:
            wp.synchronize_device(self.wp_device)
            t = time.perf_counter()
            self.timers[name] += t - self._t0
            self._t0 = t

    def close(self) -> None:
        """Nothing to release explicitly; kept for VecEnv-style callers."""
