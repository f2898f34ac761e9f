"""Compile a task's CUDA kernels ahead of time, on any machine (no GPU needed).

MuJoCo Warp's first compile for a new model takes minutes on the GPU machine. Warp's NVRTC compiles
CUDA without a driver, so this builds the task's env on the CPU with the GPU solver path (MuJoCo
Warp), resets and steps it with kernel launches intercepted (recorded, not run: only the set of
modules matters), and compiles every launched module, with the block size it was launched with, for
the given CUDA arch as CUBIN into Warp's kernel cache.
The SNN and terrain kernels (imported, not all launched here) are compiled whole. A GPU machine whose
`WARP_CACHE_PATH` points at a copy of that cache loads these modules instead of compiling them.
"""

from __future__ import annotations

import importlib
import time

import torch
import warp as wp

from .benchmark import parse_options, task_cfg

STATIC_MODULES = (
    "warp_snn.encoder_kernels",
    "warp_snn.lif_kernels",
    "warp_snn.network_kernels",
    "warp_snn.shrinking_kernels",
    "warp_terrain.generate",
    "warp_terrain.sampling",
    "warp_terrain.curriculum",
    "warp_terrain.sphere_contacts",
)


class _NoLaunch:
    """Stands in for a recorded `wp.Launch` (`record_cmd=True`): every method does nothing."""

    def __getattr__(self, name):
        return lambda *args, **kwargs: None


class LaunchRecorder:
    """Replaces `wp.launch`/`wp.launch_tiled` with no-ops that record (module, block_dim) pairs.

    Device-side control flow would spin on data that no kernel writes, so `wp.capture_while` runs
    its body once and `wp.capture_if` runs both branches once. `wp.empty` hands out zeroed arrays:
    set-up code reads some kernels' outputs back (Newton's solver turns `joint_q` into MuJoCo's
    qpos by a kernel, then runs C MuJoCo on it), and leftover memory there made the set-up fail
    at random (a mass matrix that was not positive definite).
    """

    def __init__(self):
        self.seen: dict[tuple[int, int], tuple[object, int]] = {}
        self._saved = None

    def _record(self, kernel, block_dim):
        module = kernel.module
        self.seen.setdefault((id(module), block_dim), (module, block_dim))

    def __enter__(self):
        def launch(kernel, dim=0, inputs=(), outputs=(), *args, block_dim=256, **kwargs):  # both launch forms
            self._record(kernel, block_dim)
            return _NoLaunch() if kwargs.get("record_cmd") else None

        def capture_while(condition, while_body, stream=None, **kwargs):
            while_body(**kwargs)

        def capture_if(condition, on_true=None, on_false=None, stream=None, **kwargs):
            for branch in (on_true, on_false):
                if branch is not None:
                    branch(**kwargs)

        def empty(*args, **kwargs):
            return wp.zeros(*args, **kwargs)

        self._saved = (wp.launch, wp.launch_tiled, wp.capture_while, wp.capture_if, wp.empty)
        wp.launch, wp.launch_tiled, wp.capture_while, wp.capture_if, wp.empty = (
            launch, launch, capture_while, capture_if, empty)
        return self

    def __exit__(self, *exc):
        wp.launch, wp.launch_tiled, wp.capture_while, wp.capture_if, wp.empty = self._saved
        return False


def compile_module(module, block_dim: int, arch: int) -> int:
    """Compile one module variant for `arch` as CUBIN; returns whether a binary was built (not cached).

    The GPU machine must load CUBIN too (`warp.config.cuda_output = "cubin"`): Warp would otherwise
    pick PTX there when the driver is at least as new as its bundled CUDA toolkit.
    """
    module.get_module_hash(block_dim)  # resolves the options of this block_dim variant
    options = module.resolved_options[block_dim]
    return bool(module._compile(None, output_arch=arch, use_ptx=False, options=options))


def main(argv: list[str]) -> int:
    import tasks  # noqa: PLC0415

    opts, overrides = parse_options(argv, {"task": "a1", "num_envs": 4096, "arch": 90, "steps": 2})
    tasks_to_do = str(opts["task"]).split(",")
    # every task's config first: a bad name or override stops the tool before minutes of compiling
    cfgs = {task: task_cfg("precompile", task, {"sim.backend": "warp", **overrides,
                                                "env.num_envs": int(opts["num_envs"])}) for task in tasks_to_do}
    arch = int(opts["arch"])
    wp.init()
    print(f"# kernel cache: {wp.config.kernel_cache_dir}; arch sm_{arch}", flush=True)
    variants: dict[tuple[int, int], tuple[object, int]] = {}
    for name in STATIC_MODULES:
        importlib.import_module(name)  # defines the module's kernels
        module = wp.get_module(name)
        variants[(id(module), module.options["block_dim"])] = (module, module.options["block_dim"])
    for task in tasks_to_do:
        t0 = time.perf_counter()
        with LaunchRecorder() as rec:
            env = tasks.LocomotionEnv(cfgs[task], device="cpu")
            env.reset()
            actions = torch.zeros(env.num_envs, env.num_actions)
            for _ in range(int(opts["steps"])):
                env.step(actions)
        variants.update(rec.seen)
        print(f"# {task}: {len(rec.seen)} module variants launched (env build + steps {time.perf_counter() - t0:.1f} s)", flush=True)
        del env
    t0 = time.perf_counter()
    built = 0
    for i, (module, block_dim) in enumerate(variants.values()):
        built += compile_module(module, block_dim, arch)
        if (i + 1) % 10 == 0:
            print(f"#   {i + 1}/{len(variants)} modules, {time.perf_counter() - t0:.0f} s", flush=True)
    print(f"compiled {built} binaries for {len(variants)} module variants in {time.perf_counter() - t0:.1f} s")
    return 0
