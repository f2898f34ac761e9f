"""Load a tools/<name>.py script as a module, so tests call its main(argv) in-process."""

from __future__ import annotations

import importlib.util
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def load_tool(name: str):
    spec = importlib.util.spec_from_file_location(f"tool_{name}", os.path.join(ROOT, "tools", f"{name}.py"))
    module = importlib.util.module_from_spec(spec)
    sys.path.insert(0, os.path.join(ROOT, "tools"))  # for `import _bootstrap`, which takes it off again
    spec.loader.exec_module(module)
    return module


def train_run(root, name: str, argv: list[str], task: str = "a1_flat") -> str:
    """tools/train.py in-process with `argv` under `root` as run `name`; returns the run's directory."""
    import glob  # noqa: PLC0415

    assert load_tool("train").main([*argv, f"log_root={root}", f"run_name={name}"]) == 0
    (found,) = glob.glob(os.path.join(str(root), task, f"*{name}"))
    return found


def load_checkpoint(path: str) -> dict:
    import torch  # noqa: PLC0415

    return torch.load(path, weights_only=False)
