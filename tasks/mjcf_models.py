"""The project's own MJCF robots (tasks/robot_models/*.xml) and the task values that go with them.

Cassie and the MIT Humanoid are on no package registry as a tree model (see
/work/shared/reference/robots.md section 1.1), so they were authored here from published facts.
`ROBOTS[name]` holds what a task config needs; `add_mjcf_robot` loads a file into a builder with the
flags the env uses for URDFs. Does not import Newton at module import.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

ASSET_DIR = Path(__file__).resolve().parent / "robot_models"
CASSIE_XML = ASSET_DIR / "cassie.xml"
MIT_HUMANOID_XML = ASSET_DIR / "mit_humanoid.xml"


@dataclass(frozen=True)
class MjcfRobot:
    """One robot file plus the values its task config needs (angles in rad, torques in N m)."""

    path: Path
    joint_names: tuple[str, ...]  # actuated hinges in file (= Newton DoF) order
    default_joint_angles: dict[str, float]  # joint-name substring -> angle; first match wins
    stiffness: dict[str, float]  # substring -> Kp
    damping: dict[str, float]  # substring -> Kd
    effort_limits: dict[str, float]  # substring -> |tau| max (also in the file as actuatorfrcrange)
    armature: dict[str, float]  # substring -> rotor inertia (in the file as joint armature)
    action_scale: float
    base_name: str
    foot_name: str  # substring of the foot body names
    terminate_after_contacts_on: tuple[str, ...]
    penalize_contacts_on: tuple[str, ...]
    init_pos: tuple[float, float, float]  # spawn position of the base
    base_height_target: float
    standing_height: float  # base height with the lowest geom on z = 0 at the default pose (measured)
    total_mass: float  # kg, sum of the file's body masses
    sim_dt: float
    decimation: int
    extra: dict = field(default_factory=dict)


_CASSIE_LEG = ("hip_abduction", "hip_rotation", "hip_flexion", "thigh_joint", "ankle_joint", "toe_joint")
_HUMANOID_LEG = ("hip_yaw", "hip_abad", "hip_pitch", "knee", "ankle")

CASSIE = MjcfRobot(
    path=CASSIE_XML,
    joint_names=tuple(f"{j}_{side}" for side in ("left", "right") for j in _CASSIE_LEG),
    default_joint_angles={
        "hip_abduction_left": 0.1,
        "hip_abduction_right": -0.1,
        "hip_rotation": 0.0,
        "hip_flexion": 1.0,
        "thigh_joint": -1.8,
        "ankle_joint": 1.57,
        "toe_joint": -1.57,
    },
    stiffness={
        "hip_abduction": 100.0,
        "hip_rotation": 100.0,
        "hip_flexion": 200.0,
        "thigh_joint": 200.0,
        "ankle_joint": 200.0,
        "toe_joint": 40.0,
    },
    damping={
        "hip_abduction": 3.0,
        "hip_rotation": 3.0,
        "hip_flexion": 6.0,
        "thigh_joint": 6.0,
        "ankle_joint": 6.0,
        "toe_joint": 1.0,
    },
    effort_limits={
        "hip_abduction": 112.0,
        "hip_rotation": 112.0,
        "hip_flexion": 195.0,
        "thigh_joint": 195.0,
        "ankle_joint": 195.0,
        "toe_joint": 45.0,
    },
    armature={
        "hip_abduction": 0.038125,
        "hip_rotation": 0.038125,
        "hip_flexion": 0.09344,
        "thigh_joint": 0.09344,
        "ankle_joint": 0.0,
        "toe_joint": 0.01225,
    },
    action_scale=0.5,
    base_name="pelvis",
    foot_name="toe",
    terminate_after_contacts_on=("pelvis",),
    penalize_contacts_on=(),
    init_pos=(0.0, 0.0, 1.0),
    base_height_target=1.0,  # legged_gym's base default; Cassie's base_height weight is 0 there
    standing_height=0.8545,
    total_mass=33.312,
    sim_dt=0.005,
    decimation=4,
)

MIT_HUMANOID = MjcfRobot(
    path=MIT_HUMANOID_XML,
    joint_names=tuple(f"{side}_{j}" for side in ("left", "right") for j in _HUMANOID_LEG),
    default_joint_angles={"hip_pitch": -0.2, "knee": 0.25, "hip_yaw": 0.0, "hip_abad": 0.0, "ankle": 0.0},
    stiffness={"hip": 30.0, "knee": 30.0, "ankle": 30.0},
    damping={"hip": 5.0, "knee": 5.0, "ankle": 5.0},
    effort_limits={"hip_yaw": 34.0, "hip_abad": 34.0, "hip_pitch": 72.0, "knee": 144.0, "ankle": 68.0},
    armature={"hip_yaw": 0.01188, "hip_abad": 0.01188, "hip_pitch": 0.0198, "knee": 0.0792, "ankle": 0.04752},
    action_scale=1.0,
    base_name="base",
    foot_name="foot",
    # pbrs terminates on base, legs, arms or hands; the feet are the only allowed contacts
    terminate_after_contacts_on=("base", "upper_leg", "lower_leg", "arm", "hand", "shoulder"),
    penalize_contacts_on=(),
    init_pos=(0.0, 0.0, 0.72),
    base_height_target=0.62,
    standing_height=0.690,
    total_mass=24.27,
    sim_dt=0.001,
    decimation=10,
)

ROBOTS: dict[str, MjcfRobot] = {"cassie": CASSIE, "mit_humanoid": MIT_HUMANOID}


def add_mjcf_robot(builder, robot: MjcfRobot | str | Path, *, self_collisions: bool = False, **kwargs) -> None:
    """`builder.add_mjcf` with the env's conventions: file's free base joint, no visuals, fixed joints kept.

    Call `builder.collapse_fixed_joints()` afterwards to merge the MIT Humanoid's welded arm bodies
    into its base (the env's `build_robot` does this for URDFs). Set
    `builder.default_shape_cfg.density = 0` first if you also want geoms to add no mass (every body
    here has an explicit <inertial>, so it makes no difference).
    """
    path = robot.path if isinstance(robot, MjcfRobot) else Path(robot)
    builder.add_mjcf(
        str(path),
        floating=True,
        enable_self_collisions=self_collisions,
        collapse_fixed_joints=False,
        hide_visuals=True,
        **kwargs,
    )
