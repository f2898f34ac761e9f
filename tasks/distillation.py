"""Teacher-student distillation: `tools/train.py actor=popsan teacher=<run or checkpoint>`.

Why: a PopSAN trained from scratch with PPO learns the A1's gait far more slowly than an MLP (its mean moves
in jumps under PPO's small steps; docs/benchmarks.md), while a PopSAN regressed onto a trained MLP's actions
tracks as well as the MLP. This group's follow-up (ES-Parkour) trains its spiking actor that way: an ANN
teacher, then the spiking student on its own states. Here that is rsl-rl's `Distillation` (DAgger: the
student acts, the teacher labels every visited state, the student's mean regresses onto the teacher's).

A distillation checkpoint is an ordinary training checkpoint: `actor_state_dict` is the student,
`critic_state_dict` the teacher's critic (so `init=` can fine-tune the student with PPO), beside rsl-rl's own
`student_state_dict` / `teacher_state_dict` and the teacher's configs, so `resume=`, play.py, energy.py and
the exports work without the teacher's file.

With `symmetry.augmentation=true` every stored batch is followed by its left-right mirror image, labelled with
the teacher's actions mirrored (`mirror_batches`): the student learns the teacher's behaviour and its mirror
image, so it comes out symmetric even where the teacher is not quite (rsl-rl's Distillation has no symmetry).
The teacher has to be nearly symmetric already (the sweep's `mirror_gap`): from a one-sided teacher (Cassie's
MLP, gap 0.8-1.0) the mirrored labels contradict its own and the student learns their average, a poorer gait
(docs/benchmarks.md, 2026-12-22, sixth session).
"""

from __future__ import annotations

import dataclasses

import torch
from rsl_rl.algorithms import Distillation

from . import checkpoint
from .cli import ConfigError, resume_configs
from .symmetry import augment


# what must be the same for the teacher's actions to be right labels for the student: the robot, what the actor
# sees (layout, scales, noise) and what an action means (scale, gains, policy rate)
MUST_MATCH = ("asset", "observations", "noise", "control")


def _differences(teacher_task, task_cfg) -> list[str]:
    differ = []
    for section in MUST_MATCH:
        theirs, ours = (dataclasses.asdict(getattr(c, section)) for c in (teacher_task, task_cfg))
        differ += [f"{section}.{k}" for k in ours if theirs.get(k) != ours[k]]
    for key in ("dt", "decimation"):
        if getattr(teacher_task.sim, key) != getattr(task_cfg.sim, key):
            differ.append(f"sim.{key}")
    return differ


def load_teacher(source: str, task_cfg, num_actions: int) -> dict:
    """The teacher's checkpoint payload (a run dir's newest or a file), checked against the student's task
    (`MUST_MATCH`, the policy rate, the action count), or a ConfigError that names the fields that differ."""
    try:
        path, payload = checkpoint.load_resume(source)
    except checkpoint.CheckpointError as exc:
        raise ConfigError(f"teacher: {exc}") from None
    # through the config loader: fields added since the teacher was saved take their defaults
    teacher_train, teacher_task = resume_configs(payload["config"], [])
    differ = _differences(teacher_task, task_cfg)
    if differ:
        raise ConfigError(f"teacher {path!r} was trained on another set-up ({', '.join(differ)} differ): "
                          "distill onto the teacher's task with its observation, control and timing settings")
    if int(payload["infos"]["num_actions"]) != num_actions:
        raise ConfigError(f"teacher {path!r} has {payload['infos']['num_actions']} actions, the task {num_actions}")
    return {"path": path, "config": payload["config"], "train": teacher_train,
            "actor_state_dict": payload["actor_state_dict"], "critic_state_dict": payload["critic_state_dict"]}


def teacher_from_checkpoint(payload: dict) -> dict:
    """What a distillation checkpoint keeps of its teacher (for `resume=`, which needs no teacher file)."""
    config = payload["teacher"]["config"]
    return {"path": payload["teacher"]["path"], "config": config, "train": resume_configs(config, [])[0],
            "actor_state_dict": payload["teacher_state_dict"], "critic_state_dict": payload["critic_state_dict"]}


def distillation_config(student_cfg: dict, teacher: dict, train) -> dict:
    """rsl-rl's runner dict for `Distillation`: the student's actor config, the teacher's, our DistillCfg."""
    from .trainer import rsl_rl_config  # noqa: PLC0415 - the trainer imports this module

    d = train.distill
    return {
        "num_steps_per_env": student_cfg["num_steps_per_env"],
        "obs_groups": {"student": ["policy"], "teacher": ["policy"]},
        "algorithm": {"class_name": "Distillation", "num_learning_epochs": d.num_learning_epochs,
                      "gradient_length": d.gradient_length, "learning_rate": d.learning_rate,
                      "max_grad_norm": d.max_grad_norm, "loss_type": d.loss_type},
        "student": student_cfg["actor"],
        "teacher": rsl_rl_config(teacher["train"])["actor"],
        "multi_gpu": student_cfg["multi_gpu"],
    }


def build(obs, env, student_cfg: dict, teacher: dict, train, device) -> Distillation:
    """The Distillation algorithm with the teacher's weights loaded (and its batches mirrored too with
    `symmetry.augmentation`)."""
    cfg = distillation_config(student_cfg, teacher, train)
    alg: Distillation = Distillation.construct_algorithm(obs, env, cfg, device)
    alg.load({"teacher_state_dict": teacher["actor_state_dict"]}, {"teacher": True}, strict=True)
    if train.symmetry.augmentation:
        mirror_batches(alg, env)
    return alg


def mirror_batches(alg: Distillation, env) -> None:
    """Every batch the update reads from `alg`'s storage (one rollout step of every env) followed by its mirror
    image (tasks.symmetry.augment, as PPO's minibatches): observations mirrored, the teacher's actions mirrored
    as their labels. A feedforward student's reset ignores the doubled done flags."""
    per_step = alg.storage.generator

    def with_mirror_images():
        for batch in per_step():
            batch.observations, batch.privileged_actions = augment(env, batch.observations, batch.privileged_actions)
            batch.dones = torch.cat([batch.dones, batch.dones], dim=0)
            yield batch

    alg.storage.generator = with_mirror_images


def save_payload(alg: Distillation, teacher: dict) -> dict:
    """rsl-rl's distillation state plus the keys every tool reads (`actor_state_dict`: the student)."""
    payload = alg.save()
    payload["actor_state_dict"] = payload["student_state_dict"]
    payload["critic_state_dict"] = teacher["critic_state_dict"]
    payload["teacher"] = {"path": teacher["path"], "config": teacher["config"]}
    return payload


def load_payload(alg: Distillation, payload: dict) -> None:
    """Student, teacher and optimizer back from a distillation checkpoint."""
    if "student_state_dict" not in payload:
        raise ConfigError("resume: the checkpoint is not a distillation run's (no student_state_dict)")
    alg.load(payload, {"student": True, "teacher": True, "optimizer": True}, strict=True)
