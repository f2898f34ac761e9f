"""Env throughput: `python tools/profile.py env task=a1 num_envs=4096 [steps=200 warmup=20 device=cuda:0 key=value]`.

`task=a1,anymal_b,cassie,...` benchmarks each task in turn (every name and override checked before the first
build) and ends with one Markdown table of them all, measured in the same run on the same device.

Measures, in one run and on one model:
  env   - `env.step(random actions)`: policy steps/s x num_envs (env steps/s);
  raw   - the same solver stepping the same state `decimation` times per policy step, nothing else
          (no PD kernel, no contact export, no observations/rewards/resets), as a CUDA graph on the GPU:
          once from the env's own states and PD torques of 8 random-action steps, each policy step starting
          from the state the env started that step from (the fair baseline: the same contact problems,
          fallen robots included), once going on from where the env left with those torques replayed, once
          with the last torques held;
  split - per-phase times from a second, synchronised pass (env.profile = True).
Other key=value pairs are task overrides (dotted keys, e.g. rewards.torques=-2e-4).
"""

from __future__ import annotations

import ast
import time

import numpy as np

import torch
import warp as wp

import tasks


def parse_options(argv: list[str], defaults: dict) -> tuple[dict, dict]:
    """key=value arguments -> (the tool's options, starting from `defaults`; the rest, as task overrides)."""
    opts = dict(defaults)
    overrides = {}
    for arg in argv:
        if "=" not in arg:
            raise SystemExit(f"arguments are key=value, got {arg!r}")
        key, raw = arg.split("=", 1)
        if raw.lower() in ("true", "false"):  # as tools/train.py (OmegaConf) reads them
            value = raw.lower() == "true"
        elif raw.lower() == "null":
            value = None
        else:
            try:
                value = ast.literal_eval(raw)
            except (ValueError, SyntaxError):
                value = raw
        (opts if key in opts else overrides)[key] = value
    return opts, overrides


def task_cfg(tool: str, task: str, overrides: dict):
    """`tasks.get_cfg(task, **overrides)`, or a one-line exit that names what was wrong (an unknown task, an
    unknown or badly typed override, a value the config refuses) instead of a traceback: these are the user's
    arguments, and nothing has been built yet."""
    try:
        return tasks.get_cfg(task, **overrides)
    except (KeyError, TypeError, ValueError) as exc:
        raise SystemExit(f"{tool}: {exc.args[0] if exc.args else exc}") from None


def float_list(value) -> list[float]:
    """A comma-separated option as floats: parse_options turns "1e-4" into a float and "0,1e-4" into a tuple."""
    return [float(x) for x in (value if isinstance(value, tuple | list) else str(value).split(","))]


def _parse(argv: list[str]) -> tuple[dict, dict]:
    return parse_options(argv, {"task": "a1", "num_envs": 4096, "device": None, "steps": 200, "warmup": 20})


def _time(fn, steps: int, device) -> float:
    wp.synchronize_device(device)
    t0 = time.perf_counter()
    for _ in range(steps):
        fn()
    wp.synchronize_device(device)
    return time.perf_counter() - t0


def raw_physics_stepper(env, torque_pool=None, state_pool=None):
    """A callable doing `decimation` bare solver steps (with Newton's contact detection where the env uses
    it) on the env's model/state (a CUDA graph on GPU).

    With `torque_pool` (joint_f arrays), each call first loads the next one into the control, so the
    torques change every policy step as they do in the env; without it the last torques are held. With
    `state_pool` ((joint_q, joint_qd) pairs, one per torque set) each call also starts from that state (two
    device copies of a few hundred kB: noise against the substeps)."""
    solver, state, control, dt, dec = env.solver, env.state, env.control, env.sim_dt, env.decimation

    def substeps(torques=None, start=None):
        if start is not None:
            wp.copy(state.joint_q, start[0])
            wp.copy(state.joint_qd, start[1])
        if torques is not None:
            wp.copy(control.joint_f, torques)
        for _ in range(dec):
            if env.collision is not None:  # Newton's contact detection is part of the physics
                env.detect_contacts(state)
            solver.step(state, state, control, env.contacts if env.collision is not None else None, dt)

    pool = list(torque_pool) if torque_pool else [None]
    starts = list(state_pool) if state_pool else [None] * len(pool)
    if len(starts) != len(pool):
        raise ValueError(f"state_pool has {len(starts)} states for {len(pool)} torque sets")
    dev = env.wp_device
    k = [0]
    if dev.is_cuda and dev.is_mempool_enabled and env.cfg.sim.use_cuda_graph:
        graphs = []
        with wp.ScopedDevice(dev):
            for torques, start in zip(pool, starts, strict=True):
                substeps(torques, start)
                with wp.ScopedCapture(device=dev) as cap:
                    substeps(torques, start)
                graphs.append(cap.graph)

        def replay():
            wp.capture_launch(graphs[k[0] % len(graphs)])
            k[0] += 1

        return replay

    def run():
        substeps(pool[k[0] % len(pool)], starts[k[0] % len(pool)])
        k[0] += 1

    return run


def constraint_rows_report(env, step, samples: int = 8) -> str | None:
    """How full MuJoCo Warp's constraint rows and contact slots run over `samples` env steps (host reads
    after each step, outside the timings), and how many solver iterations the last substep took; None on C
    MuJoCo. Rows past njmax are dropped by the solver: the contacts behind them do not push back, so this is
    the line to read when it warns of an overflow. Under a CUDA graph the solver iterates until the slowest
    env has converged, so the maximum iteration count, not the mean, is what a step costs."""
    data = getattr(env.solver, "mjw_data", None)
    if env.backend != "warp" or data is None or not hasattr(data, "nefc"):
        return None
    rows, contacts, iters, collision = [], [], [], []
    for _ in range(samples):
        step()
        rows.append(data.nefc.numpy().copy())
        contacts.append(int(data.nacon.numpy()[0]))
        iters.append(data.solver_niter.numpy().copy())
        collision.append(_collision_counts(env))
    rows, iters = np.stack(rows), np.stack(iters)
    over = int((rows > data.njmax).any(axis=0).sum())
    limit = env.solver.mjw_model.opt.iterations
    return (f"constraint rows per env ({samples} steps): max {int(rows.max())}, 99th percentile "
            f"{np.percentile(rows, 99):.0f}, mean {rows.mean():.1f} of njmax {data.njmax}; envs over it: {over} of "
            f"{rows.shape[1]}; contacts in use: max {max(contacts):,} of {data.naconmax:,}\n"
            f"solver iterations per env (last substep): max {int(iters.max())}, 99th percentile "
            f"{np.percentile(iters, 99):.0f}, mean {iters.mean():.2f} of at most {limit}; slowest env per step: "
            f"mean {iters.max(axis=1).mean():.1f}" + _collision_line(collision, _collision_capacity(env), samples))


def _collision_counts(env) -> dict[str, int]:
    """The work counters of Newton's collision pipeline after the last substep's pass (empty without one):
    shape pairs out of the broad phase, heightfield triangles the midphase handed to the narrow phase (cells
    not wholly below a shape's box), GJK/MPR candidates, and the contacts in the buffer (with
    `sim.analytic_sphere_contacts` the closed-form sphere contacts appended after the pipeline included, and
    the number of spheres taken out of the pipeline)."""
    pipe = getattr(env, "collision", None)
    if pipe is None:
        return {}
    narrow = pipe.narrow_phase
    counters = {"shape pairs": pipe.broad_phase_pair_count, "triangle pairs": narrow.triangle_pairs_count,
                "GJK candidates": narrow.gjk_candidate_pairs_count, "contacts": env.contacts.rigid_contact_count}
    counts = {name: int(c.numpy()[0]) for name, c in counters.items() if c is not None}
    if (spheres := getattr(env, "sphere_contacts", None)) is not None:
        counts["closed-form spheres"] = int(spheres.spheres.shape[0])
    return counts


def _collision_capacity(env) -> dict[str, int]:
    """The capacities the counters are held against (Newton drops what passes them)."""
    pipe = getattr(env, "collision", None)
    if pipe is None:
        return {}
    return {"triangle pairs": int(pipe.narrow_phase.max_triangle_pairs),
            "contacts": int(env.contacts.rigid_contact_max)}


def _collision_line(counts: list[dict[str, int]], caps: dict[str, int], samples: int) -> str:
    """One line of the collision pipeline's counters (max over the sampled steps, with its capacity where
    Newton has one: pairs past it are dropped, and the contacts behind them with them)."""
    if not counts or not counts[0]:
        return ""
    parts = [f"{name} max {max(c[name] for c in counts):,}" + (f" of {cap:,}" if (cap := caps.get(name)) else "")
             for name in counts[0]]
    return f"\nNewton collision pipeline ({samples} steps, last substep): " + ", ".join(parts)


def _task_names(value) -> list[str]:
    """`task=a1` or `task=a1,cassie,humanoid` (parse_options leaves the list a string, or a tuple of names)."""
    names = [str(t).strip() for t in (value if isinstance(value, tuple | list) else str(value).split(","))]
    return [t for t in names if t]


def main(argv: list[str]) -> int:
    opts, overrides = _parse(argv)
    names = _task_names(opts["task"])
    n = int(opts["num_envs"])
    cfgs = [task_cfg("profile env", t, {**overrides, "env.num_envs": n}) for t in names]  # every task checked first
    rows = [bench_task(t, cfg, opts) for t, cfg in zip(names, cfgs, strict=True)]
    if len(rows) > 1:  # one table of every robot, measured in this run on this device
        print(f"# summary: {n} envs each, one after the other on {rows[0]['device']}")
        print("| task | env.step | raw physics (env states+torques) | env / raw | env / its own physics phase | "
              "split: " + " / ".join(rows[0]["split"]) + " |")
        print("|---|---|---|---|---|---|")
        for r in rows:
            print(f"| {r['task']} | {r['env_ms']:.3f} ms, {r['env_fps'] / 1e3:.1f}k env-steps/s | "
                  f"{r['raw_ms']:.3f} ms, {r['raw_fps'] / 1e3:.1f}k | {r['env_ms'] / r['raw_ms']:.2f}x | "
                  f"{r['own_physics']:.2f}x | " + " / ".join(f"{v:.1f}" for v in r["split"].values()) + " % |")
    return 0


def bench_task(task: str, cfg, opts: dict) -> dict:
    """One task's env benchmark, printed; its figures for the summary table."""
    n, steps, warmup = int(opts["num_envs"]), int(opts["steps"]), int(opts["warmup"])
    t0 = time.perf_counter()
    print(f"# building {task} with {n} envs ...", flush=True)
    env = tasks.LocomotionEnv(cfg, device=opts["device"])
    build_s = time.perf_counter() - t0
    print(f"# built in {build_s:.1f} s (model, solver, kernel compiles, CUDA graph capture); warming up", flush=True)
    dev = env.wp_device
    gen = torch.Generator(device=env.torch_device).manual_seed(0)
    pool = [torch.rand(n, env.num_actions, generator=gen, device=env.torch_device) * 2 - 1 for _ in range(8)]
    k = [0]

    def env_step():
        env.step(pool[k[0] % len(pool)])
        k[0] += 1

    t1 = time.perf_counter()
    _time(env_step, warmup, dev)
    print(f"# {warmup} warm-up steps took {time.perf_counter() - t1:.1f} s", flush=True)
    env_s = _time(env_step, steps, dev)

    rows_line = constraint_rows_report(env, env_step)

    # the env's own states and PD torques of 8 random-action steps: the state each step started from
    # and the torques of its last substep, replayed one pair per policy step by the raw runs
    torque_pool, state_pool = [], []
    for _ in range(8):
        state_pool.append((wp.clone(env.state.joint_q), wp.clone(env.state.joint_qd)))
        env_step()
        torque_pool.append(wp.clone(env.control.joint_f))

    # Three baselines. From the env's own states with its torques: the same contact problems as the env's,
    # robots falling and just reset included (the fair one). Going on from the state the env left with the
    # torques replayed: no resets, so fallen robots stay down (a robot dropped with zero torques piles
    # every foot and leg onto the ground). The last torques held: an easier problem for the solver (the
    # robots settle, its iterations stop early)
    raw_rows = []
    for label, torques, states in (("raw physics (env states+torques)", torque_pool, state_pool),
                                   ("raw physics (env torques replayed)", torque_pool, None),
                                   ("raw physics (torques held)", None, None)):
        raw = raw_physics_stepper(env, torques, states)
        _time(raw, warmup, dev)
        raw_rows.append((label, _time(raw, steps, dev)))
    raw_s = raw_rows[0][1]
    env.reset()

    env.profile = True
    for key in env.timers:
        env.timers[key] = 0.0
    prof_steps = max(1, steps // 4)
    _time(env_step, prof_steps, dev)
    env.profile = False
    split_total = sum(env.timers.values())

    name = dev.name if dev.is_cuda else "CPU"
    cfg = env.cfg
    print(f"# tasks env benchmark: task={task} num_envs={n} device={dev} ({name})")
    print(
        f"# backend={env.backend} dt={cfg.sim.dt} decimation={cfg.sim.decimation} obs={env.num_obs} "
        f"cuda_graph={env._graph is not None} build={build_s:.1f}s steps={steps}"
    )
    print(f"{'what':<34}{'ms/step':>10}{'env steps/s':>16}")
    print(f"{'env.step (random actions)':<34}{1e3 * env_s / steps:>10.3f}{n * steps / env_s:>16,.0f}")
    for label, seconds in raw_rows:
        print(f"{label:<34}{1e3 * seconds / steps:>10.3f}{n * steps / seconds:>16,.0f}")
    print(f"env / raw physics (env states+torques) time: {env_s / raw_s:.2f}x (target <= 1.3x); "
          f"/ torques replayed from where the env left: {env_s / raw_rows[1][1]:.2f}x; "
          f"/ torques held: {env_s / raw_rows[2][1]:.2f}x")
    if rows_line:
        print(rows_line)
    print(f"split (synchronised pass, {prof_steps} steps, total {1e3 * split_total / prof_steps:.3f} ms/step):")
    shares = {key: 100.0 * value / split_total if split_total > 0 else 0.0 for key, value in env.timers.items()}
    for key, value in env.timers.items():
        print(f"  {key:<14}{1e3 * value / prof_steps:>10.3f} ms{shares[key]:>8.1f} %")
    physics = env.timers.get("physics", 0.0)
    own_physics = split_total / physics if physics > 0 else float("nan")
    if physics > 0:
        print(f"env step / its own physics phase (PD + solver substeps, same pass): {own_physics:.2f}x")
    return {"task": task, "device": f"{dev} ({name})", "env_ms": 1e3 * env_s / steps, "env_fps": n * steps / env_s,
            "raw_ms": 1e3 * raw_s / steps, "raw_fps": n * steps / raw_s, "own_physics": own_physics, "split": shares}
