"""`python tools/profile.py train task=a1 num_envs=4096 [iterations=5 actors=popsan,mlp key=value ...]`.

Times PPO iterations of each actor on the same task and card, one after the other, each from the same reset
env (`actors=` also takes `popsan_readout`, the PopSAN with `policy.frozen=[encoder,synapses]`: PPO on its
readout alone, decoding the rates the rollout recorded; `popsan_readout_recompute`, the same re-running the
frozen layers; `mlp_sync_free` and `popsan_readout_sync_free`, with `ppo.sync_free_update=true`; `mlp_graph`
and `popsan_readout_graph`, with `ppo.graph_update=true`, warmed up one iteration more, as its capture takes
the second update): collection (env stepping + actor inference + PPO's per-step bookkeeping), learning (PPO
update), end-to-end env-steps/s,
and a per-kernel table (launches, total and mean time) of one iteration from Warp's timing API (CUDA only).
The actor inference share is measured by timing the actor alone on the rollout's observations, the env
stepping by replaying the last rollout's actions; the rest of the collection is rsl-rl's per-step
bookkeeping (critic, sampling, storage) and the episode statistics. The replayed steps run once more with
each env phase synchronised (physics, observations, rewards, resets, as `profile.py env` splits them). Scoring the update's policy shift and
logging come on top (the end-to-end figure counts every part).
`trace=true` also prints torch.profiler's per-op table of one PPO update (`alg.update()` only, after a
rollout), sorted by GPU time on CUDA: where the learning phase's time goes beyond the Warp kernels.
Other key=value pairs are training or task overrides, as for tools/train.py; `init=<checkpoint>` times a trained
policy (the robots it drives load the physics differently from a fresh network's flailing ones), which then
takes one actor type per command; `terrain_level=4` puts every robot on that level with the curriculum held (the
throughput a run has once its curriculum got there: on an H100 from a reset, 3 % less on level 4 than on level 0
and 8 % less on level 8, 2026-12-22). `warmup=N` runs N iterations before the timed ones (default: 1, or
2 with the graphed update): the robots have walked away from their reset poses by then, and the physics costs
more (on an H100 a real run's collection rose from 248 to 299 ms per iteration over its first 9 iterations,
2026-12-22), so the first iterations after a reset flatter a run's throughput.
"""

from __future__ import annotations

import itertools
import os
import time

import torch
import warp as wp

from .cli import ConfigError, parse_train_args, split_options
from .env import LocomotionEnv
from .param_groups import READOUT_ONLY
from .trainer import Trainer

# profile-only actor names: (actor, extra overrides)
SYNC_FREE, GRAPH = "ppo.sync_free_update=true", "ppo.graph_update=true"
VARIANTS = {"popsan_readout": ("popsan", [READOUT_ONLY]),
            "popsan_readout_recompute": ("popsan", [READOUT_ONLY, "policy.readout_cache=false"]),
            "popsan_readout_sync_free": ("popsan", [READOUT_ONLY, SYNC_FREE]),
            "popsan_readout_graph": ("popsan", [READOUT_ONLY, GRAPH]),
            "mlp_sync_free": ("mlp", [SYNC_FREE]), "mlp_graph": ("mlp", [GRAPH])}
LABELS = {"popsan": "PopSAN", "popsan_readout": "PopSAN (readout only)",
          "popsan_readout_recompute": "PopSAN (readout only, rates recomputed)",
          "popsan_readout_sync_free": "PopSAN (readout only, sync-free update)",
          "popsan_readout_graph": "PopSAN (readout only, graphed update)",
          "mlp_sync_free": "MLP (sync-free update)", "mlp_graph": "MLP (graphed update)"}


def _parse(argv: list[str]) -> tuple[dict, list[str]]:
    opts = {"iterations": "5", "actors": "popsan,mlp", "kernels": "true", "trace": "false", "terrain_level": "",
            "warmup": ""}
    given, rest = split_options(argv, opts)
    return {**opts, **given}, rest


def _count(value: str, key: str) -> int:
    try:
        count = int(value)
    except ValueError:
        count = -1
    if count < 0:
        raise SystemExit(f"profile train: {key}={value}: a count of iterations >= 0")
    return count


def _hold(env: LocomotionEnv, value: str) -> None:
    """`terrain_level=`: every robot on that level from the start, the curriculum held there."""
    try:
        env.hold_terrain_level(int(value))
    except ValueError as exc:  # not an integer, past the top level, a task on a plane
        raise SystemExit(f"profile train: terrain_level={value}: {exc}") from None


def _sync(device: str) -> None:
    if device.startswith("cuda"):
        torch.cuda.synchronize(device)


def _actor_inference_time(trainer: Trainer, steps: int) -> float:
    """Seconds for `steps` deterministic actor forwards on the current observations."""
    obs = trainer.env.get_observations()
    actor = trainer.actor
    with torch.inference_mode():
        for _ in range(3):
            actor(obs, stochastic_output=True)
        _sync(trainer.device)
        t0 = time.perf_counter()
        for _ in range(steps):
            actor(obs, stochastic_output=True)
        _sync(trainer.device)
    return time.perf_counter() - t0


def _replay(trainer: Trainer):
    """A function that steps the env with the last rollout's next action, from its first one on."""
    env, actions, count = trainer.env, trainer.alg.storage.actions, itertools.count()
    return lambda: env.step(actions[next(count) % actions.shape[0]])


def _env_step_time(trainer: Trainer, steps: int) -> tuple[float, dict[str, float]]:
    """Seconds for `steps` env steps alone, replaying the last rollout's actions (the policy's action statistics,
    not random ones, which reset and load the solver differently); then the seconds of each env phase
    (physics, rewards, resets, observations) over as many replayed steps with every phase synchronised
    (`env.profile`): their sum above the first figure is the host work the unsynchronised step hides."""
    env = trainer.env
    with torch.inference_mode():
        _replay(trainer)()
        _sync(trainer.device)
        step = _replay(trainer)
        t0 = time.perf_counter()
        for _ in range(steps):
            step()
        _sync(trainer.device)
        elapsed = time.perf_counter() - t0
        env.profile, saved = True, dict(env.timers)
        for key in env.timers:
            env.timers[key] = 0.0
        try:
            step = _replay(trainer)
            for _ in range(steps):
                step()
        finally:
            env.profile = False
        phases = dict(env.timers)
        env.timers.update(saved)
    return elapsed, phases


def _solver_load(trainer: Trainer) -> str | None:
    """MuJoCo Warp's constraint rows, contacts and solver iterations over 8 env steps replaying the rollout's
    actions (tasks.benchmark.constraint_rows_report; host reads, outside every timing): what the physics of a
    step costs depends on them, and a policy's robots load them differently from random actions."""
    from .benchmark import constraint_rows_report  # noqa: PLC0415

    with torch.inference_mode():
        return constraint_rows_report(trainer.env, _replay(trainer))


def _kernel_table(trainer: Trainer) -> None:
    wp.timing_begin(cuda_filter=wp.TIMING_KERNEL)
    trainer.learn(trainer.iteration + 1)
    results = wp.timing_end()
    table: dict[str, list[float]] = {}
    for r in results:
        entry = table.setdefault(r.name, [0, 0.0])
        entry[0] += 1
        entry[1] += r.elapsed
    print(f"{'kernel':<60} {'launches':>9} {'total ms':>10} {'mean us':>9}")
    for name, (count, total) in sorted(table.items(), key=lambda kv: -kv[1][1])[:25]:
        print(f"{name[:60]:<60} {count:>9} {total:>10.3f} {1e3 * total / count:>9.1f}")


def _update_trace(trainer: Trainer, rows: int = 30) -> None:
    """torch.profiler table of one PPO update of `trainer` (its rollout is collected outside the trace)."""
    from torch.profiler import ProfilerActivity, profile  # noqa: PLC0415

    update = trainer.alg.update
    cuda = trainer.device.startswith("cuda")
    traced = {}

    def traced_update():
        _sync(trainer.device)
        activities = [ProfilerActivity.CPU] + ([ProfilerActivity.CUDA] if cuda else [])
        with profile(activities=activities) as prof:
            losses = update()
            _sync(trainer.device)
        traced["prof"] = prof
        return losses

    trainer.alg.update = traced_update
    try:
        trainer.learn(trainer.iteration + 1)
    finally:
        trainer.alg.update = update
    sort = "self_cuda_time_total" if cuda else "self_cpu_time_total"
    print("# trace: one PPO update (torch.profiler)")
    print(traced["prof"].key_averages().table(sort_by=sort, row_limit=rows, max_name_column_width=60), flush=True)


def main(argv: list[str]) -> int:
    opts, rest = _parse(argv)
    iterations = int(opts["iterations"])
    level = opts["terrain_level"]
    warmup = _count(opts["warmup"] or "0", "warmup")
    results = {}
    env = None
    for actor in opts["actors"].split(","):
        base, extra = VARIANTS.get(actor, (actor, []))
        try:
            train, task = parse_train_args([*rest, f"actor={base}", *extra, "max_iterations=1000000"])
        except ConfigError as exc:
            raise SystemExit(f"profile train: {exc}") from None
        if env is None:
            env = LocomotionEnv(task, device=train.device)
            if level:
                _hold(env, level)
            start = env.state_dict()
        # every variant from the same start (robot states, random streams, curriculum levels): on an H100
        # (2026-12-22) the env stepping of one command's variants rose from 272 to 364 ms per iteration in
        # turn, each going on from the robots its predecessors had left, which biased their ratios
        env.load_state_dict(start)
        name = torch.cuda.get_device_name(train.device) if train.device.startswith("cuda") else "CPU"
        try:
            trainer = Trainer(train, task, env, log_dir=None)
        except ConfigError as exc:  # init= of another shape, a missing teacher, ...
            raise SystemExit(f"profile train: {exc}") from None
        # warm-up: compiles, allocator, graphs; `warmup=N` more iterations let the robots walk away from their
        # reset poses first (2026-12-22, H100: a run's collection rose from 248 to 299 ms per iteration over its
        # first 9 iterations on level 0, so the first iterations after a reset flatter the throughput)
        trainer.learn(max(2 if train.ppo.graph_update else 1, warmup))
        warmed = trainer.iteration
        steps = trainer.rsl_cfg["num_steps_per_env"]
        collect = learn = other = 0.0
        for _ in range(iterations):
            _sync(train.device)
            t0 = time.perf_counter()
            trainer.learn(trainer.iteration + 1)
            _sync(train.device)
            total = time.perf_counter() - t0
            collect += trainer.last_collect_time
            learn += trainer.last_learn_time
            other += total - trainer.last_collect_time - trainer.last_learn_time
        inference = _actor_inference_time(trainer, steps) * iterations
        stepping, phases = _env_step_time(trainer, steps)
        stepping *= iterations
        per_it = (collect + learn + other) / iterations
        fps = steps * env.num_envs / per_it
        results[actor] = (per_it, fps)
        how = "".join(f", {flag}" for flag in ("graph_training", "backward_tf32", "weight_tf32")
                      if base == "popsan" and getattr(train.policy, flag))
        how += f", frozen {list(train.policy.frozen)}" if train.policy.frozen else ""
        how += ", readout cache" if trainer.readout_cache else ""
        how += ", sync-free update" if train.ppo.sync_free_update else ""
        how += ", graphed update" if train.ppo.graph_update else ""
        how += f", weights from {os.path.basename(str(train.init))}" if train.init else ""
        how += f", every robot on terrain level {level}" if level else ""
        how += f", after {warmed} warm-up iterations" if opts["warmup"] else ""
        print(f"# {train.task}, {env.num_envs} envs, actor {actor}, T={train.timesteps}{how}, on {name}: "
              f"{iterations} iterations of {steps} steps")
        ms = {k: v / iterations * 1e3 for k, v in dict(collect=collect, inference=inference, stepping=stepping,
                                                        learn=learn, other=other).items()}
        print(f"  per iteration {per_it * 1e3:.1f} ms = collection {ms['collect']:.1f} ms (of which actor inference "
              f"{ms['inference']:.1f} ms, env stepping {ms['stepping']:.1f} ms, PPO's bookkeeping the rest "
              f"{ms['collect'] - ms['inference'] - ms['stepping']:.1f} ms) + learning {ms['learn']:.1f} ms + "
              f"update scoring and logging {ms['other']:.1f} ms; end-to-end {fps / 1e3:.1f}k env-steps/s")
        split = ", ".join(f"{k} {v / steps * 1e3:.2f}" for k, v in phases.items())
        print(f"  env phases per step, each synchronised (replayed actions): {split} ms; sum "
              f"{sum(phases.values()) / steps * 1e3:.2f} ms against {ms['stepping'] / steps:.2f} ms unsynchronised")
        rows = _solver_load(trainer)
        if rows:
            print("  under this policy's actions: " + rows.replace("\n", "\n  "))
        if opts["kernels"].lower() == "true" and train.device.startswith("cuda"):
            _kernel_table(trainer)
        if opts["trace"].lower() == "true":
            _update_trace(trainer)
    # the summary last, after the kernel tables: a job's output tail keeps every actor's figures
    for actor, (per_it, fps) in results.items():
        print(f"# summary {actor}: {per_it * 1e3:.1f} ms per iteration, {fps / 1e3:.1f}k env-steps/s")
    for actor, label in LABELS.items():
        if actor in results and "mlp" in results:
            print(f"# {label} / MLP wall time per iteration: {results[actor][0] / results['mlp'][0]:.2f}")
    return 0
