"""Left-right mirror images of the observations and actions, for rsl-rl's symmetry extension.

`symmetry.augmentation=true` appends every PPO minibatch's mirror image to it (Mittal et al. 2024, rsl-rl's
`Symmetry`): the policy and value losses see each sample and its reflection, so the policy learns to turn and
step right as it does left. A policy trained without it can drift to one side (docs/benchmarks.md,
2026-12-22: Cassie's spiking student turned right at half its left rate). `symmetry.mirror_loss_coef=c` adds
c times the squared gap between the actions on mirrored observations and the mirrored actions. In a
distillation (`teacher=`) augmentation labels each batch's mirror image with the teacher's mirrored actions
(tasks/distillation.py).

The mirror is the reflection y -> -y of the base frame. Every observation entry maps to a sign times one
entry, plus an offset for the humanoid's contact schedule (`ObservationMirror`):
- linear velocity, projected gravity: (x, -y, z); angular velocity (a pseudo-vector): (-x, y, -z);
- commands: (vx, -vy, -yaw rate);
- joint positions (relative to the default pose; absolute in the humanoid's layout), velocities and last
  actions: each joint takes its partner's value (names with left/right, FL/FR, LF/RF, ... swapped), negated
  for joints about roll or yaw axes (the task's `asset.mirror_flip_joints`: hip abduction and rotation);
- height scan: the point at (x, -y) (the scan grid is symmetric in y);
- foot contacts (privileged and the humanoid's): the partner foot;
- gait clock [sin, cos] of the phase: negated (the mirror image is half a period on, the other foot's
  turn), and the humanoid's contact schedule s becomes 1 - s;
- friction and added base mass: unchanged;
- a readout-caching PopSAN's stored output rates: the rates it recorded for the mirror image (the spiking
  layers are not symmetric, so those are computed, not permuted).
tests/test_symmetry.py checks it against the robots themselves: the mirrored joint configuration puts every
body where the mirror image of its partner is, and the mirrored state gives the mirrored observation rows.
"""

from __future__ import annotations

import weakref

import numpy as np
import torch
from tensordict import TensorDict

from warp_snn.rsl_rl_actor import READOUT_RATES, READOUT_RATES_MIRRORED

from . import observations as obs_mod

RATE_SWAP = {READOUT_RATES: READOUT_RATES_MIRRORED, READOUT_RATES_MIRRORED: READOUT_RATES}

SIDES = {"left": "right", "FL": "FR", "RL": "RR", "LF": "RF", "LH": "RH"}
SIDES.update({v: k for k, v in list(SIDES.items())})
# (sign per component) of the base-frame vectors under y -> -y
VECTOR_SIGNS = {"lin_vel": (1, -1, 1), "ang_vel": (-1, 1, -1), "gravity": (1, -1, 1), "commands": (1, -1, -1)}


def mirror_name(name: str) -> str:
    """The partner of a joint or body: its "_"-separated side token swapped (left_knee -> right_knee,
    FR_hip_joint -> FL_hip_joint); a name without one is its own partner (the base)."""
    return "_".join(SIDES.get(token, token) for token in name.split("_"))


def partner_indices(names: list[str], what: str) -> np.ndarray:
    index = {n: i for i, n in enumerate(names)}
    missing = [n for n in names if mirror_name(n) not in index]
    if missing:
        raise ValueError(f"symmetry: {what} {missing[0]!r} has no mirror partner {mirror_name(missing[0])!r}")
    return np.array([index[mirror_name(n)] for n in names], dtype=np.int64)


def joint_mirror(joint_names: list[str], flip: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """(partner index, sign) of each actuated joint: joint j of the mirror image is sign[j] x joint perm[j]."""
    perm = partner_indices(joint_names, "joint")
    sign = np.array([-1.0 if any(f in n for f in flip) else 1.0 for n in joint_names], dtype=np.float32)
    return perm, sign


def scan_mirror(points_xy: np.ndarray) -> np.ndarray:
    """Index of the point at (x, -y) for every height-scan point (x, y)."""
    key = {(round(float(x), 5), round(float(y), 5)): i for i, (x, y) in enumerate(points_xy)}
    try:
        return np.array([key[(round(float(x), 5), round(float(-y), 5) + 0.0)] for x, y in points_xy], dtype=np.int64)
    except KeyError:
        raise ValueError("symmetry: the height-scan grid is not symmetric in y") from None


class ObservationMirror:
    """Signed permutations (plus offsets) of an env's policy and critic rows and of its actions."""

    def __init__(self, env) -> None:
        cfg, info = env.cfg, env.robot
        flip = tuple(cfg.asset.mirror_flip_joints)
        if not flip:
            raise ValueError(f"symmetry: task {cfg.name!r} names no asset.mirror_flip_joints (the joints whose "
                             "angle changes sign in the mirror image)")
        jperm, jsign = joint_mirror(list(info.joint_names), flip)
        feet = [info.body_names[b] for b in info.feet_bodies]
        fperm = partner_indices(feet, "foot")
        scan = scan_mirror(env.scanner.points_body[:, :2].cpu().numpy()) if env.num_heights else np.zeros(0, np.int64)
        layout = obs_mod.policy_layout(env.num_actions, env.num_heights, cfg.observations.layout, env.n_feet,
                                       cfg.observations.gait_clock)
        perm, sign, offset = [], [], []

        def add(local_perm, local_sign, local_offset=None):
            start = len(perm)
            perm.extend(start + np.asarray(local_perm))
            sign.extend(local_sign)
            offset.extend(np.zeros(len(local_perm)) if local_offset is None else local_offset)

        for name, width in layout:
            if name in VECTOR_SIGNS:
                add(range(3), VECTOR_SIGNS[name])
            elif name in ("dof_pos", "dof_vel", "actions"):
                add(jperm, jsign)
            elif name == "heights":
                add(scan, np.ones(width))
            elif name == "contact":
                add(fperm, np.ones(width))
            elif name == "phase":
                add(range(2), (-1, -1))
            elif name == "contact_schedule":
                add([0], [-1], [1.0])
            elif name == "base_z":
                add([0], [1])
            else:
                raise ValueError(f"symmetry: no mirror for the observation slice {name!r}")
        if len(perm) != env.num_obs:
            raise AssertionError(f"symmetry: mirrored {len(perm)} of {env.num_obs} policy entries")
        dev = env.torch_device
        self.groups = {"policy": self._tensors(perm, sign, offset, dev)}
        if env.num_privileged_obs > env.num_obs:  # friction, added mass, one contact flag per foot
            add([0, 1], [1, 1])
            add(fperm, np.ones(len(fperm)))
        self.groups["critic"] = self._tensors(perm, sign, offset, dev)
        if len(perm) != env.num_privileged_obs:
            raise AssertionError(f"symmetry: mirrored {len(perm)} of {env.num_privileged_obs} critic entries")
        self.action_perm = torch.as_tensor(jperm, device=dev)
        self.action_sign = torch.as_tensor(jsign, device=dev)

    @staticmethod
    def _tensors(perm, sign, offset, device):
        return (torch.as_tensor(np.asarray(perm, dtype=np.int64), device=device),
                torch.as_tensor(np.asarray(sign, dtype=np.float32), device=device),
                torch.as_tensor(np.asarray(offset, dtype=np.float32), device=device))

    def row(self, group: str, x: torch.Tensor) -> torch.Tensor:
        perm, sign, offset = self.groups[group]
        return x.index_select(-1, perm) * sign + offset

    def observations(self, obs: TensorDict) -> TensorDict:
        """The mirror image of every group; a readout-caching PopSAN's stored output rates swap with the rates
        it recorded for the mirror image (warp_snn.rsl_rl_actor: both are in the rollout's samples)."""
        out = {}
        for key in obs.keys():
            if key in RATE_SWAP:
                if RATE_SWAP[key] not in obs.keys():
                    raise ValueError(f"symmetry: the samples hold {key!r} but not {RATE_SWAP[key]!r} (a readout-"
                                     "caching actor records the mirror image's rates with symmetry on)")
                out[key] = obs[RATE_SWAP[key]]
            elif key in self.groups:
                out[key] = self.row(key, obs[key])
            else:
                raise ValueError(f"symmetry: no mirror for the observation group {key!r}")
        return TensorDict(out, batch_size=obs.batch_size)

    def actions(self, actions: torch.Tensor) -> torch.Tensor:
        return actions.index_select(-1, self.action_perm) * self.action_sign


_MIRRORS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def observation_mirror(env) -> ObservationMirror:
    """The env's ObservationMirror, built once per env."""
    if env not in _MIRRORS:
        _MIRRORS[env] = ObservationMirror(env)
    return _MIRRORS[env]


def augment(env, obs: TensorDict | None = None, actions: torch.Tensor | None = None):
    """rsl-rl's `data_augmentation_func`: the samples followed by their mirror images (2 B rows), for
    observations and actions alike (None stays None)."""
    mirror = observation_mirror(env)
    out_obs = None if obs is None else torch.cat([obs, mirror.observations(obs)], dim=0)
    out_actions = None if actions is None else torch.cat([actions, mirror.actions(actions)], dim=0)
    return out_obs, out_actions
