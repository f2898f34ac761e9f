"""PPO pulled toward a teacher's actions ("kickstarting", Schmitt et al. 2018, arXiv 1803.03835):
`tools/train.py actor=popsan kickstart.teacher=<run or checkpoint> [init=<distilled run>]`.

Why: distillation (`teacher=`, tasks/distillation.py) gives a PopSAN that walks, but under PPO from it the walk
wanders on the CPU (docs/benchmarks.md, 2026-12-14 night and 2026-12-15 morning: half the forward speed gone at
iteration 60, back at 100, single commands dropping out between checkpoints): the spiking actor's mean jumps
under PPO's steps and nothing pulls it back. Here the PPO policy loss gains
weight x mean((student mean - teacher action)^2) on every minibatch, the teacher (any trained actor of the same
set-up, `distillation.MUST_MATCH`) labelling the minibatch's observations; the weight falls linearly from
`kickstart.coef` to 0 over `kickstart.decay_iterations` PPO iterations, after which the run is plain PPO and
may improve on the teacher. The checkpoint keeps the teacher's weights and config (`kickstart_teacher`), so
`resume=` needs no teacher file.
"""

from __future__ import annotations

import torch

from warp_snn.ppo_loop import SurrogatePPO

from .cli import ConfigError, resume_configs
from .distillation import load_teacher

ALGORITHM = "tasks.kickstart:KickstartPPO"


class KickstartPPO(SurrogatePPO):
    """rsl-rl's PPO (with the optional KL penalty) plus `kickstart_weight` x the student-teacher action MSE.

    `teacher` (set with `set_teacher`) maps the batch's observations to actions; the trainer sets
    `kickstart_weight` before each update (`KickstartCfg.weight`). Reported: `kickstart_mse`.
    """

    def __init__(self, actor, critic, storage, kickstart_coef: float = 1.0, **kwargs) -> None:
        super().__init__(actor, critic, storage, **kwargs)
        self.kickstart_weight = float(kickstart_coef)
        self.teacher: torch.nn.Module | None = None

    def set_teacher(self, teacher: torch.nn.Module) -> None:
        self.teacher = teacher.eval()
        for p in self.teacher.parameters():
            p.requires_grad_(False)

    def policy_loss(self, batch, actions_log_prob):
        loss, parts = super().policy_loss(batch, actions_log_prob)
        if self.teacher is None:
            raise RuntimeError("KickstartPPO: set_teacher() before update()")
        with torch.no_grad():
            target = self.teacher(batch.observations)
        mean = self.actor.output_distribution_params[0][: target.shape[0]]
        mse = (mean - target).pow(2).mean()
        return loss + self.kickstart_weight * mse, {**parts, "kickstart_mse": mse.detach()}


def teacher_source(train, task_cfg, num_actions: int, resume_payload: dict | None) -> dict:
    """The teacher (path, config, train cfg, actor weights): from a resumed checkpoint, else its file."""
    if resume_payload is not None and "kickstart_teacher" in resume_payload:
        saved = resume_payload["kickstart_teacher"]
        return {**saved, "train": resume_configs(saved["config"], [])[0]}
    teacher = load_teacher(train.kickstart.teacher, task_cfg, num_actions)
    if teacher["train"].rma.phase != "off":
        raise ConfigError(f"kickstart.teacher {teacher['path']!r} is an RMA run: its actor needs the env factors "
                          "or a history; pass a teacher that acts on the policy observations alone")
    return teacher


def build_teacher(env, teacher: dict) -> torch.nn.Module:
    """The teacher's actor (its own class and sizes, from its config) on the env's policy observations."""
    from .play import build_actor  # noqa: PLC0415 - play imports the trainer, which imports this module

    return build_actor(teacher["train"], env, teacher["actor_state_dict"])


def saved_teacher(teacher: dict) -> dict:
    """What a kickstarted run's checkpoint keeps of its teacher."""
    return {"path": teacher["path"], "config": teacher["config"], "actor_state_dict": teacher["actor_state_dict"]}
