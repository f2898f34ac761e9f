"""Locomotion task configuration: plain dataclasses with legged_gym's defaults.

A task file (`tasks/a1.py`, ...) builds a `LocomotionCfg` and changes only what differs from these
defaults. `tasks.registry.apply_overrides` edits a config from dotted keys (`rewards.torques=-2e-4`).
Lengths in metres, angles in radians, times in seconds, forces in newtons.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field


@dataclass
class EnvCfg:
    num_envs: int = 4096
    episode_length_s: float = 20.0
    send_timeouts: bool = True  # time-outs are flagged in extras["time_outs"] for bootstrapping
    seed: int = 0


@dataclass
class SimCfg:
    dt: float = 0.005  # physics step (200 Hz)
    decimation: int = 4  # physics steps per policy step (50 Hz policy)
    policy_hz: float | None = None  # if set, re-derives dt and decimation (see `resolve_timing`)
    max_physics_dt: float = 0.005  # upper bound on dt when policy_hz is given
    gravity: float = -9.81
    # "auto": MuJoCo Warp on CUDA, C MuJoCo ("mujoco_cpu") on the CPU; "warp" forces MuJoCo Warp.
    backend: str = "auto"
    use_cuda_graph: bool = True
    nconmax: int = 64  # contact slots per env (MuJoCo Warp narrow phase); ~6 used standing
    njmax: int | None = None  # constraint rows per env; None: every contact slot + a limit per dof
    iterations: int | None = None  # solver iterations (None: MuJoCo default)
    ls_iterations: int | None = None
    cone: str = "pyramidal"
    # Newton's default contact gap (0.1 m) makes MuJoCo report every geom pair closer than 0.2 m
    # as an (inactive) contact: hundreds per robot on a heightfield. Only touching pairs matter here.
    contact_gap: float = 0.0
    env_spacing: float = 3.0  # grid spacing of env origins on a plane
    # contact detection for the MuJoCo Warp backend: "mujoco" = MuJoCo Warp's own; "newton" = Newton's
    # CollisionPipeline every substep, handed to the solver (MuJoCo Warp's sphere/box-heightfield contacts report
    # impossible depths at step edges and launch robots: docs/benchmarks.md); "auto" = newton on a heightfield,
    # mujoco on a plane. C MuJoCo ("mujoco_cpu") always detects its own.
    contacts: str = "auto"
    # Newton's pipeline only: merge the heightfield-triangle contacts of each shape pair in its global reducer
    # (Newton's default); False writes each triangle's contacts directly (docs/benchmarks.md: what each costs)
    reduce_contacts: bool = True
    # Newton's pipeline only: spheres (feet) collide with the heightfield in closed form
    # (warp_terrain.sphere_contacts) instead of Newton's GJK/MPR against triangle prisms, its costliest kernel
    # (A1 rough on an H100: 1.29x the env-steps/s; docs/benchmarks.md). None: wherever Newton's pipeline meets a
    # heightfield; True: required (an error elsewhere); False: Newton's GJK/MPR for them too
    analytic_sphere_contacts: bool | None = None


@dataclass
class AssetCfg:
    urdf: str = ""  # path relative to the asset root (see tasks.assets), or absolute
    package: str = "example-robot-data"  # pip distribution that ships the robot files
    package_subdir: str = "cmeel.prefix/share/example-robot-data/robots"
    base_name: str = "base"  # body whose pose/velocity is the robot's base
    foot_name: str = "foot"  # substring of foot body names
    penalize_contacts_on: tuple[str, ...] = ()
    terminate_after_contacts_on: tuple[str, ...] = ("base",)
    keep_fixed_joints: tuple[str, ...] = ()  # substrings of fixed joints not to collapse (feet)
    self_collisions: bool = False
    armature: float | None = 0.0  # None keeps the robot file's per-joint values (MJCF rotor inertias)
    joint_damping: float | None = 0.0
    # substrings of the actuated joints whose angle changes sign in the left-right mirror image (roll and yaw
    # axes: hip abduction, rotation); the rest take their partner's angle as it is (tasks/symmetry.py)
    mirror_flip_joints: tuple[str, ...] = ()


@dataclass
class InitStateCfg:
    pos: tuple[float, float, float] = (0.0, 0.0, 1.0)
    rot: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)  # xyzw
    # joint name substring -> default angle; the longest matching key wins (the most specific)
    default_joint_angles: dict[str, float] = field(default_factory=dict)
    joint_pos_scale_range: tuple[float, float] = (0.5, 1.5)  # reset: q = q_default * U(range)
    base_vel_range: float = 0.5  # reset: all 6 base velocities U(-r, r)
    xy_offset_range: float = 1.0  # reset: base xy U(-r, r) around the env origin (rough terrain)


@dataclass
class ControlCfg:
    # joint name substring -> gain; the longest matching key wins (the most specific)
    stiffness: dict[str, float] = field(default_factory=lambda: {"joint": 10.0})
    damping: dict[str, float] = field(default_factory=lambda: {"joint": 1.0})
    action_scale: float = 0.5
    clip_actions: float = 100.0
    effort_limit_scale: float = 1.0  # torques are clipped to scale * URDF effort


@dataclass
class CommandRanges:
    lin_vel_x: tuple[float, float] = (-1.0, 1.0)
    lin_vel_y: tuple[float, float] = (-1.0, 1.0)
    ang_vel_yaw: tuple[float, float] = (-1.0, 1.0)
    heading: tuple[float, float] = (-math.pi, math.pi)


@dataclass
class CommandsCfg:
    resampling_time: float = 10.0
    heading_command: bool = True  # yaw rate = clip(heading_stiffness * wrap(heading - yaw), yaw range)
    heading_stiffness: float = 0.5
    small_command_threshold: float = 0.2  # |v_xy| <= this -> linear command zeroed
    ranges: CommandRanges = field(default_factory=CommandRanges)


@dataclass
class ObsScales:
    lin_vel: float = 2.0
    ang_vel: float = 0.25
    dof_pos: float = 1.0
    dof_vel: float = 0.05
    height_measurements: float = 5.0


@dataclass
class ObservationsCfg:
    scales: ObsScales = field(default_factory=ObsScales)
    clip_observations: float = 100.0
    height_offset: float = 0.5  # height obs = clip(base_z - offset - h, -1, 1) * scale
    privileged: bool = True  # critic group adds friction, added mass, foot contact states
    # "legged_gym" (default) or "pbrs_humanoid" (38 values for the MIT Humanoid; see tasks/observations.py)
    layout: str = "legged_gym"
    base_z_scale: float = 1.0 / 0.6565  # pbrs_humanoid: base z obs = z * scale (also the base-height phi's scale)
    gait_period: float = 1.0  # phase = frac(t_since_reset / period), 1 s as in the pbrs_humanoid reference
    # legged_gym layout: append a gait clock [sin, cos](2 pi phase) after the actions (off in legged_gym; the
    # pbrs_humanoid layout always has it): an open-loop periodic input a policy can time its steps on
    gait_clock: bool = False
    contact_schedule_eps: float = 0.2  # pbrs_humanoid: smoothness of the square-wave contact schedule
    # height-scan grid in the base's yaw frame [m]; None: legged_gym's 17 x 11 points, 0.1 m apart
    height_points_x: list[float] | None = None
    height_points_y: list[float] | None = None
    # RMA (tasks/rma.py): an "env_factors" group (friction, added base mass, the per-joint motor strengths) and,
    # when > 0, a "history" group of the last `history_length` proprioceptive policy rows (the row without its
    # height scan), oldest first, flattened to (N, history_length x width); a reset env's history is its first row
    env_factors: bool = False
    history_length: int = 0


@dataclass
class NoiseScales:
    lin_vel: float = 0.1
    ang_vel: float = 0.2
    gravity: float = 0.05
    dof_pos: float = 0.01
    dof_vel: float = 1.5
    height_measurements: float = 0.1
    # pbrs_humanoid layout only (reference values in tasks/humanoid.py)
    base_z: float = 0.05
    contact: float = 0.1


@dataclass
class NoiseCfg:
    add_noise: bool = True
    noise_level: float = 1.0
    scales: NoiseScales = field(default_factory=NoiseScales)


@dataclass
class RewardsCfg:
    """Reward term weights (legged_gym "scales"; multiplied by the policy dt) and their parameters.

    A weight of 0 disables its term: the reward kernel skips it. The term list is
    `tasks.rewards.REWARD_TERMS`.
    """

    tracking_lin_vel: float = 1.0
    tracking_ang_vel: float = 0.5
    lin_vel_z: float = -2.0
    ang_vel_xy: float = -0.05
    orientation: float = 0.0
    torques: float = -1e-5
    dof_vel: float = 0.0
    dof_acc: float = -2.5e-7
    base_height: float = 0.0
    feet_air_time: float = 1.0
    collision: float = -1.0
    action_rate: float = -0.01
    termination: float = 0.0
    stand_still: float = 0.0
    feet_stumble: float = 0.0
    dof_pos_limits: float = 0.0
    dof_vel_limits: float = 0.0
    torque_limits: float = 0.0
    feet_contact_forces: float = 0.0
    no_fly: float = 0.0  # 1 when exactly one foot is in contact (legged_gym's Cassie)
    # potential-based shaping (Jeon et al. 2023): (phi(s') - phi(s)) / dt, 0 on the first step after
    # a reset and on a done step; phis in tasks/rewards.py
    ori_pb: float = 0.0
    base_height_pb: float = 0.0
    joint_reg_pb: float = 0.0
    # parameters
    only_positive_rewards: bool = True
    tracking_sigma: float = 0.25
    soft_dof_pos_limit: float = 1.0
    soft_dof_vel_limit: float = 1.0
    soft_torque_limit: float = 1.0
    base_height_target: float = 1.0
    max_contact_force: float = 100.0
    feet_air_time_target: float = 0.5
    # tracking_lin_vel error per axis divided by (1 + |cmd|) (the PBRS humanoid's variant)
    tracking_lin_vel_normalized: bool = False
    pbrs_sigma: float = 0.5  # sigma of the PBRS phis' exp kernels
    pbrs_base_height_scale: float = 1.0 / 0.6565  # base-height phi error = (h - target) * scale


@dataclass
class TerminationCfg:
    """Extra termination rules (None = off), on top of the contact terminations and the time-out."""

    max_lin_vel: float | None = None  # |v_base| > this
    max_ang_vel: float | None = None  # |omega_base| > this
    max_tilt: float | None = None  # |g_x| or |g_y| of the projected gravity > this
    min_base_height: float | None = None  # base z above the ground below this


@dataclass
class DomainRandCfg:
    randomize_friction: bool = True
    friction_range: tuple[float, float] = (0.5, 1.25)
    randomize_base_mass: bool = False
    added_mass_range: tuple[float, float] = (-1.0, 1.0)
    push_robots: bool = True
    push_interval_s: float = 15.0
    max_push_vel_xy: float = 1.0
    # per env and joint, a factor on the PD torque (before the effort clamp), drawn once at creation: RMA's
    # motor strength (Kumar et al. 2021), one of the env factors `observations.env_factors` exposes
    randomize_motor_strength: bool = False
    motor_strength_range: tuple[float, float] = (0.9, 1.1)


@dataclass
class TerrainCfg:
    mesh_type: str = "heightfield"  # "plane" or "heightfield" (warp_terrain)
    curriculum: bool = True
    max_init_terrain_level: int = 5
    num_rows: int = 10
    num_cols: int = 20
    friction: float = 1.0
    measure_heights: bool = True  # 187-point height scan in the observation
    params: dict = field(default_factory=dict)  # extra warp_terrain.TerrainCfg fields


@dataclass
class LocomotionCfg:
    name: str = "locomotion"
    env: EnvCfg = field(default_factory=EnvCfg)
    sim: SimCfg = field(default_factory=SimCfg)
    asset: AssetCfg = field(default_factory=AssetCfg)
    init_state: InitStateCfg = field(default_factory=InitStateCfg)
    control: ControlCfg = field(default_factory=ControlCfg)
    commands: CommandsCfg = field(default_factory=CommandsCfg)
    observations: ObservationsCfg = field(default_factory=ObservationsCfg)
    noise: NoiseCfg = field(default_factory=NoiseCfg)
    rewards: RewardsCfg = field(default_factory=RewardsCfg)
    termination: TerminationCfg = field(default_factory=TerminationCfg)
    domain_rand: DomainRandCfg = field(default_factory=DomainRandCfg)
    terrain: TerrainCfg = field(default_factory=TerrainCfg)

    def to_dict(self) -> dict:
        """Plain nested dict (rsl-rl's loggers store it with the run)."""
        return dataclasses.asdict(self)

    @property
    def policy_dt(self) -> float:
        return self.sim.dt * self.sim.decimation


def resolve_timing(cfg: LocomotionCfg) -> None:
    """If `sim.policy_hz` is set, derive decimation = ceil(1 / (policy_hz * max_physics_dt)) and dt from it.

    50 Hz -> dt 0.005, decimation 4; 500 Hz -> dt 0.002, decimation 1.
    """
    hz = cfg.sim.policy_hz
    if hz is None:
        return
    if not hz > 0:
        raise ValueError(f"sim.policy_hz must be > 0, got {hz!r}")
    policy_dt = 1.0 / float(hz)
    decimation = max(1, math.ceil(policy_dt / cfg.sim.max_physics_dt - 1e-9))
    cfg.sim.decimation = decimation
    cfg.sim.dt = policy_dt / decimation


def validate(cfg: LocomotionCfg) -> None:
    """Raise ValueError naming the first bad field."""
    if not isinstance(cfg.env.num_envs, int) or cfg.env.num_envs <= 0:
        raise ValueError(f"env.num_envs must be a positive int, got {cfg.env.num_envs!r}")
    if not cfg.sim.dt > 0:
        raise ValueError(f"sim.dt must be > 0, got {cfg.sim.dt!r}")
    if not isinstance(cfg.sim.decimation, int) or cfg.sim.decimation < 1:
        raise ValueError(f"sim.decimation must be an int >= 1, got {cfg.sim.decimation!r}")
    if cfg.sim.backend not in ("auto", "warp", "mujoco_cpu"):
        raise ValueError(f"sim.backend must be 'auto', 'warp' or 'mujoco_cpu', got {cfg.sim.backend!r}")
    if cfg.sim.contacts not in ("auto", "mujoco", "newton"):
        raise ValueError(f"sim.contacts must be 'auto', 'mujoco' or 'newton', got {cfg.sim.contacts!r}")
    if cfg.terrain.mesh_type not in ("plane", "heightfield"):
        raise ValueError(f"terrain.mesh_type must be 'plane' or 'heightfield', got {cfg.terrain.mesh_type!r}")
    if not cfg.asset.urdf:
        raise ValueError("asset.urdf is empty: the task must name its robot file")
    if cfg.observations.layout not in ("legged_gym", "pbrs_humanoid"):
        layout = cfg.observations.layout
        raise ValueError(f"observations.layout must be 'legged_gym' or 'pbrs_humanoid', got {layout!r}")
    if cfg.observations.gait_clock and cfg.observations.layout != "legged_gym":
        raise ValueError("observations.gait_clock applies to the legged_gym layout (pbrs_humanoid has its own phase)")
    if not isinstance(cfg.observations.history_length, int) or cfg.observations.history_length < 0:
        raise ValueError(f"observations.history_length must be an int >= 0, got {cfg.observations.history_length!r}")
    low, high = cfg.domain_rand.motor_strength_range
    if cfg.domain_rand.randomize_motor_strength and not 0 < low <= high:
        raise ValueError(f"domain_rand.motor_strength_range must be 0 < low <= high, got {(low, high)}")
    if not cfg.observations.gait_period > 0:
        raise ValueError(f"observations.gait_period must be > 0, got {cfg.observations.gait_period!r}")
    if not cfg.env.episode_length_s > 0:
        raise ValueError(f"env.episode_length_s must be > 0, got {cfg.env.episode_length_s!r}")
