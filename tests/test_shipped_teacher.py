"""checkpoints/a1_flat_mlp_h200_392.pt, the A1-flat MLP trained on an H200 (docs/benchmarks.md, 2026-12-15), kept
as the teacher for `teacher=`: it still loads and walks in this code's env (a change to the observations, the
control or the robot model that a trained policy cannot follow shows here first), CPU."""

from __future__ import annotations

import os

import pytest

TEACHER = os.path.join(os.path.dirname(__file__), "..", "checkpoints", "a1_flat_mlp_h200_392.pt")


@pytest.mark.parametrize("command", [[0.8, 0.0, 0.0], [0.0, 0.5, 0.0]])
def test_the_shipped_teacher_walks(command):
    from tasks import checkpoint
    from tasks.cli import resume_configs
    from tasks.command_sweep import command_response

    _, payload = checkpoint.load_resume(TEACHER)
    assert "optimizer_state_dict" not in payload  # stripped: a teacher, not a run to resume
    train, task = resume_configs(payload["config"], [])
    assert (train.task, train.actor, payload["iter"]) == ("a1_flat", "mlp", 392)
    (row,) = command_response(train, task, payload["actor_state_dict"], [command], num_envs=2, steps=100,
                              settle_steps=50, device="cpu")
    assert row.resets == 0
    assert row.tracking_lin_vel > 0.9  # measured 0.98-0.99 over 100 steps after 50 (2026-12-15)
    assert abs(row.vx - command[0]) < 0.15 and abs(row.vy - command[1]) < 0.15
