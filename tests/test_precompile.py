"""tools/precompile.py: launches are recorded (not run) through an env build and step, and a recorded
module compiles to an sm_90 CUBIN without a GPU."""

from __future__ import annotations

import pytest
import torch
import warp as wp

import tasks
from tasks.precompile import LaunchRecorder, compile_module


def test_recorder_sees_the_env_modules_and_restores_warp():
    saved = (wp.launch, wp.launch_tiled, wp.capture_while, wp.capture_if)
    with LaunchRecorder() as rec:
        env = tasks.make("a1_flat", num_envs=2, device="cpu", **{"sim.backend": "warp"})
        env.reset()
        env.step(torch.zeros(2, env.num_actions))
    names = {module.name for module, _ in rec.seen.values()}
    assert {"tasks.observations", "tasks.rewards"} <= names
    assert any(name.startswith("mujoco_warp") for name in names)  # the solver's kernels, incl. its while loop
    assert (wp.launch, wp.launch_tiled, wp.capture_while, wp.capture_if) == saved


def test_a_module_compiles_to_cubin_offline(tmp_path, monkeypatch):
    wp.init()
    if 90 not in (wp._src.context.runtime.nvrtc_supported_archs or ()):
        pytest.skip("this Warp build has no NVRTC for sm_90")
    import tasks.commands  # noqa: F401 - defines the module's kernels

    module = wp.get_module("tasks.commands")
    assert module.kernels
    monkeypatch.setattr(wp.config, "kernel_cache_dir", str(tmp_path))
    assert compile_module(module, module.options["block_dim"], 90)
    assert list(tmp_path.rglob("*.sm90.cubin"))
    assert not compile_module(module, module.options["block_dim"], 90)  # cached now
