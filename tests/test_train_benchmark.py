"""`tools/profile.py train` on the CPU: both actors timed, and the summary printed last (a job's output tail keeps
every actor's figures, which the per-kernel tables had pushed out of a 40-line tail on 2026-12-15)."""

from __future__ import annotations

import re

from tool_loader import SMALL_A1_FLAT


def test_the_train_benchmark_ends_with_every_actors_summary(capsys):
    from tasks.train_benchmark import main

    argv = [*SMALL_A1_FLAT, "policy.actor_hidden_dims=[32,16]", "timesteps=3", "iterations=1"]
    assert main(argv) == 0
    lines = [line for line in capsys.readouterr().out.splitlines() if line.startswith("#")]
    summary = re.compile(r"^# summary (popsan|mlp): ([\d.]+) ms per iteration, ([\d.]+)k env-steps/s$")
    matches = [summary.match(line) for line in lines[-3:-1]]
    assert [m.group(1) for m in matches if m] == ["popsan", "mlp"]
    per_it = {m.group(1): float(m.group(2)) for m in matches}
    ratio = float(lines[-1].rsplit(":", 1)[1])
    assert lines[-1].startswith("# PopSAN / MLP wall time per iteration")
    assert abs(ratio - per_it["popsan"] / per_it["mlp"]) < 0.02 * ratio + 0.01
    for m in matches:  # 8 envs x 4 steps per iteration
        assert abs(8 * 4 / (float(m.group(2)) / 1e3) / 1e3 - float(m.group(3))) < 0.02 * float(m.group(3)) + 0.05
