"""The policies shipped in checkpoints/ (stripped: weights, config, no optimizer) still load and walk in this
code's env: a change to the observations, the control or the robot model that a trained policy cannot follow
shows here first, CPU.

- `a1_flat_mlp_h200_392.pt`: the A1-flat MLP trained on an H200 (docs/benchmarks.md, 2026-12-15 night), the
  teacher for `teacher=` and `kickstart.teacher=`;
- `a1_flat_popsan_cpu_kickstart_150.pt`: a spiking A1-flat policy (PopSAN (512, 256, 128), T = 5) distilled from
  that MLP for 250 iterations and then trained 150 PPO iterations with the teacher's pull (`init=`,
  `kickstart.coef=5 kickstart.decay_iterations=1000`), all on 64 CPU envs (docs/benchmarks.md, 2026-12-15 early
  morning);
- `a1_flat_popsan_h100_distill_ppo_268.pt`: the same PopSAN distilled from that MLP at 4096 envs on an H100 for 60
  iterations, then trained 268 iterations by plain PPO (`init=`, `init_std=0.6`; docs/benchmarks.md, 2026-12-15
  morning);
- `a1_rough_mlp_h100_1500.pt`: the A1-rough MLP trained 1500 iterations on an H100 from terrain level 0
  (`terrain.max_init_terrain_level=0`; docs/benchmarks.md, 2026-12-15 late morning), mean level 5.2 at the end,
  the teacher for a rough-terrain PopSAN. It walks backward, sideways and turns, but not straight forward (so
  the test holds it to what it does);
- `a1_rough_popsan_h100_readout_ppo_652.pt`: **a spiking A1-rough policy** (PopSAN (512, 256, 128), T = 5, 235
  observations): distilled from that MLP at 4096 envs on an H100 (100 + 500 iterations), then 652 PPO iterations
  on its readout alone (`policy.frozen=[encoder,synapses]`, 144 of its 1.39 M parameters), mean terrain level
  4.74 at the end (docs/benchmarks.md, 2026-12-21 late evening). It inherits the teacher's forward hole;
- `anymal_c_rough_popsan_h200_readout_ppo_460.pt`: **a spiking ANYmal-C rough policy**, the same recipe on an H200
  (an MLP teacher 650 iterations from level 0, 100 iterations of distillation, 460 of readout-only PPO), mean
  terrain level 3.98 at the end (docs/benchmarks.md, 2026-12-22). It walks forward too, and turns;
- `cassie_popsan_h100_distill_1318.pt`: **a spiking Cassie policy** on the pyramid stairs (PopSAN (512, 256, 128),
  T = 5, 169 observations), distilled at 4096 envs on an H100 from an MLP teacher (1177 iterations, level 5.65):
  600 iterations with symmetry, 201 plain, then 1318 plain from level 0 (`init=` each time), mean terrain level
  5.9 at the end (docs/benchmarks.md, 2026-12-22 seventh session). It walks forward and turns both ways."""

from __future__ import annotations

import os

import pytest

SHIPPED = os.path.join(os.path.dirname(__file__), "..", "checkpoints")
POLICIES = {"a1_flat_mlp_h200_392.pt": ("mlp", 392), "a1_flat_popsan_cpu_kickstart_150.pt": ("popsan", 150),
            "a1_flat_popsan_h100_distill_ppo_268.pt": ("popsan", 268)}


def shipped_response(name: str, expect: tuple, command: list[float], sim: dict | None = None, **kwargs):
    """The shipped policy `name` checked to be stripped and to be (task, actor, iteration) `expect`, then rolled
    out deterministically under `command` on 2 CPU envs for 100 steps (the last 50 measured), with the task's
    `sim` fields set from `sim` if given."""
    from tasks import checkpoint
    from tasks.cli import resume_configs
    from tasks.command_sweep import command_response

    _, payload = checkpoint.load_resume(os.path.join(SHIPPED, name))
    assert "optimizer_state_dict" not in payload  # stripped: a policy, not a run to resume
    train, task = resume_configs(payload["config"], [])
    assert (train.task, train.actor, payload["iter"]) == expect
    for key, value in (sim or {}).items():
        setattr(task.sim, key, value)
    (row,) = command_response(train, task, payload["actor_state_dict"], [command], num_envs=2, steps=100,
                              settle_steps=50, device="cpu", **kwargs)
    return row


@pytest.mark.parametrize("command", [[0.8, 0.0, 0.0], [0.0, 0.5, 0.0]])
@pytest.mark.parametrize("name", sorted(POLICIES))
def test_the_shipped_policies_walk(name, command):
    row = shipped_response(name, ("a1_flat", *POLICIES[name]), command)
    assert row.resets == 0
    assert row.tracking_lin_vel > 0.9  # measured 0.96-0.99 in the 8-env sweeps of docs/benchmarks.md (2026-12-15)
    assert abs(row.vx - command[0]) < 0.15 and abs(row.vy - command[1]) < 0.15


ROUGH = {"a1_rough_mlp_h100_1500.pt": ("mlp", 1500), "a1_rough_popsan_h100_readout_ppo_652.pt": ("popsan", 652)}


@pytest.mark.parametrize("command", [[-0.8, 0.0, 0.0], [0.0, 0.5, 0.0]])
@pytest.mark.parametrize("name", sorted(ROUGH))
def test_the_shipped_rough_policies_walk_a_level_3_tile(name, command):
    row = shipped_response(name, ("a1", *ROUGH[name]), command, terrain_level=3)
    assert row.resets == 0
    # measured 0.92-0.97 (MLP, 8-env sweeps on levels 0, 3, 5, 2026-12-15) and 0.89-0.97 (PopSAN, levels 2, 4, 6,
    # 2026-12-21)
    assert row.tracking_lin_vel > 0.8
    assert abs(row.vx - command[0]) < 0.2 and abs(row.vy - command[1]) < 0.2


@pytest.mark.parametrize("command", [[-0.8, 0.0, 0.0], [0.0, 0.5, 0.0]])
def test_the_shipped_rough_popsan_walks_on_closed_form_foot_contacts(command):
    """The A1-rough student, trained on Newton's GJK contacts, walks as well on MuJoCo Warp (CPU) with the feet's
    contacts in closed form (`sim.analytic_sphere_contacts`; 8-env sweep, level 3, 2026-12-22: vx -0.73 / -0.72,
    vy +0.46 / +0.45 with and without)."""
    row = shipped_response("a1_rough_popsan_h100_readout_ppo_652.pt", ("a1", "popsan", 652), command,
                           sim={"backend": "warp", "analytic_sphere_contacts": True}, terrain_level=3)
    assert row.resets == 0 and row.tracking_lin_vel > 0.8
    assert abs(row.vx - command[0]) < 0.2 and abs(row.vy - command[1]) < 0.2


@pytest.mark.parametrize("command", [[0.8, 0.0, 0.0], [0.0, 0.5, 0.0], [0.5, 0.0, 0.5]])
def test_the_shipped_anymal_c_popsan_walks_forward_sideways_and_turns_on_a_level_3_tile(command):
    # these 2 envs, 2026-12-22: vx +0.74 (tracking 0.95), vy +0.45 (0.97), and vx +0.48 with yaw +0.47 rad/s under
    # [0.5, 0, 0.5]; no resets (the 8-env sweep on level 3: +0.61, +0.43, +0.49 / +0.52)
    row = shipped_response("anymal_c_rough_popsan_h200_readout_ppo_460.pt", ("anymal_c", "popsan", 460), command,
                           terrain_level=3)
    assert row.resets == 0
    assert row.tracking_lin_vel > 0.85
    assert abs(row.vx - command[0]) < 0.15 and abs(row.vy - command[1]) < 0.15
    assert abs(row.yaw_rate - command[2]) < 0.15


@pytest.mark.parametrize("command", [[0.8, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0]])
def test_the_shipped_cassie_popsan_walks_forward_and_turns_both_ways_on_a_level_3_stairs_tile(command):
    # these 2 envs, 2026-12-22 (seventh session): vx +0.82 under [0.8, 0, 0], yaw +0.56 / -0.60 rad/s under +-1
    # (drifting back ~0.1-0.2 m/s as it turns), no resets (the 8-env sweep on level 3: +0.57 with 1 fall of 8,
    # +0.49 / -0.65; its MLP teacher +0.74, +0.70 / -0.57)
    row = shipped_response("cassie_popsan_h100_distill_1318.pt", ("cassie", "popsan", 1318), command,
                           terrain_level=3)
    assert row.resets == 0
    if command[2] == 0.0:
        assert abs(row.vx - command[0]) < 0.25 and abs(row.vy) < 0.25
    else:  # turns the commanded way at more than a third of the rate
        assert row.yaw_rate * command[2] > 0.35
