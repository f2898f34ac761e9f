"""A fully spiking policy in one command: the three stages that made the shipped rough-terrain PopSANs
(docs/benchmarks.md, A1 2026-12-21, ANYmal-C 2026-12-22), run one after the other and resumable as a whole.

1. `teacher`: an ELU MLP trained by PPO (`actor=mlp`), which learns where a PopSAN from scratch does not;
2. `student`: a PopSAN distilled from it (`teacher=`, DAgger);
3. `readout`: PPO on the student's readout alone (`init= init_std=0.6 policy.frozen=[encoder,synapses]`), the
   only PPO that kept a distilled student's walk and improved it.

Each stage is an ordinary train.py run in `<recipe dir>/<stage>` (checkpoints, TensorBoard, `resume=`,
play.py, strip_checkpoint.py all work on it). `resume=<recipe dir>` skips the finished stages and resumes the
unfinished one from its last checkpoint, so a stopped recipe loses at most `save_interval` iterations.
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import os
import sys

from . import checkpoint
from .cli import CPU_MAX_ITERATIONS, ConfigError, parse_dotlist, parse_train_args, split_options
from .param_groups import READOUT_ONLY
from .train_run import train_run

STAGES = ("teacher", "student", "readout")
# measured (4096 envs): the rough MLPs reached level 3 at 518-909 iterations, 100 of distillation sufficed,
# the readout PPO reached level 3 within 233-275 of its iterations
GPU_ITERATIONS = {"teacher": 1000, "student": 100, "readout": 500}
OWN_KEYS = ("actor", "teacher", "init", "init_std", "max_iterations", "policy.frozen", "fresh_optimizer",
            "kickstart.teacher")
RECIPE_FILE = "recipe.json"
PROG = "train_spiking.py"


@dataclasses.dataclass
class Recipe:
    """What a recipe directory's recipe.json holds: the arguments every stage shares and each stage's length."""

    args: list[str]
    iterations: dict[str, int]


# keys of the PPO stages only: distillation mirrors its batches with symmetry.augmentation but has no mirror loss
PPO_ONLY = ("symmetry.mirror_loss_coef",)


def stage_args(recipe: Recipe, recipe_dir: str, stage: str) -> list[str]:
    """train.py arguments that start `stage` of the recipe in `recipe_dir` (the student's without the
    PPO-only keys: `symmetry.augmentation=true` mirrors every stage's minibatches, the mirror loss is PPO's)."""
    shared = [a for a in recipe.args if stage != "student" or not a.startswith(PPO_ONLY)]
    own = {"teacher": ["actor=mlp"],
           "student": ["actor=popsan", f"teacher={os.path.join(recipe_dir, 'teacher')}"],
           "readout": ["actor=popsan", f"init={os.path.join(recipe_dir, 'student')}", "init_std=0.6",
                       READOUT_ONLY]}[stage]
    return [*shared, *own, f"max_iterations={recipe.iterations[stage]}"]


def _iterations(opts: dict, base: dict[str, int]) -> dict[str, int]:
    out = dict(base)
    for stage in STAGES:
        raw = opts.get(f"{stage}_iterations")
        if raw is not None:
            if not raw.isdigit() or int(raw) < 1:
                raise ConfigError(f"{stage}_iterations must be a positive integer, got {raw!r}")
            out[stage] = int(raw)
    return out


def _new_recipe(opts: dict, args: list[str]) -> tuple[Recipe, str]:
    given = parse_dotlist(args, [])
    clash = [k for k in OWN_KEYS if _has(given, k)]
    if clash:
        raise ConfigError(f"{clash[0]}= is set by the recipe's stages; see `{PROG} --help`")
    # every stage's arguments checked before the first one trains (the student's teacher does not exist yet)
    train, _ = parse_train_args([*args, "actor=mlp"])
    parse_train_args([*args, "actor=popsan", READOUT_ONLY])
    on_gpu = train.device.startswith("cuda")
    recipe = Recipe(args, _iterations(opts, GPU_ITERATIONS if on_gpu else dict.fromkeys(STAGES, CPU_MAX_ITERATIONS)))
    stamp = datetime.datetime.now().strftime("%Y-%m-%d_%H-%M-%S")
    name = f"{stamp}_{given.get('run_name') or 'spiking'}"
    recipe_dir = os.path.abspath(os.path.join(train.log_root, train.task, name))  # stages find each other from any cwd
    os.makedirs(recipe_dir, exist_ok=False)
    _write(recipe, recipe_dir)
    return recipe, recipe_dir


def _has(tree: dict, dotted: str) -> bool:
    for part in dotted.split("."):
        if not isinstance(tree, dict) or part not in tree:
            return False
        tree = tree[part]
    return True


def _write(recipe: Recipe, recipe_dir: str) -> None:
    tmp = os.path.join(recipe_dir, f".tmp_{RECIPE_FILE}")
    with open(tmp, "w") as f:
        json.dump(dataclasses.asdict(recipe), f, indent=1)
    os.replace(tmp, os.path.join(recipe_dir, RECIPE_FILE))


def _load(recipe_dir: str, opts: dict, rest: list[str]) -> Recipe:
    path = os.path.join(recipe_dir, RECIPE_FILE)
    if not os.path.isfile(path):
        raise ConfigError(f"resume: {recipe_dir!r} is not a recipe directory (no {RECIPE_FILE})")
    if any(not a.startswith("device=") for a in rest):
        raise ConfigError("resume= takes only device= and <stage>_iterations= besides (the rest is in recipe.json)")
    with open(path) as f:
        saved = json.load(f)
    recipe = Recipe(saved["args"], _iterations(opts, saved["iterations"]))
    _write(recipe, recipe_dir)
    return recipe


def _done(stage_dir: str) -> int:
    """The last checkpoint's iteration of a stage, 0 when it has none (yet)."""
    if not os.path.isdir(stage_dir):
        return 0
    found = checkpoint.list_checkpoints(stage_dir)
    return found[-1][0] if found else 0


def run(argv: list[str]) -> int:
    """The recipe from the command line (see the module docstring); returns the process's exit code."""
    opts, rest = split_options(argv, ["resume", *(f"{s}_iterations" for s in STAGES)])
    try:
        if "resume" in opts:
            recipe_dir = os.path.abspath(opts["resume"])
            recipe = _load(recipe_dir, opts, rest)
            device = [a for a in rest if a.startswith("device=")]
        else:
            recipe, recipe_dir = _new_recipe(opts, rest)
            device = []
    except ConfigError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    print(f"recipe {recipe_dir}: " + ", ".join(f"{s} {recipe.iterations[s]}" for s in STAGES) + " iterations")
    for stage in STAGES:
        stage_dir = os.path.join(recipe_dir, stage)
        target, done = recipe.iterations[stage], _done(stage_dir)
        if done >= target:
            print(f"{stage}: done ({done} iterations)")
            continue
        print(f"{stage}: " + (f"resuming at {done} of {target}" if done else f"starting, {target} iterations"))
        if done:
            result = train_run([f"resume={stage_dir}", f"max_iterations={target}", *device], prog=PROG)
        else:
            result = train_run([*stage_args(recipe, recipe_dir, stage), *device], log_dir=stage_dir, prog=PROG)
        if result.rc != 0:
            return result.rc
        if result.iteration < target:
            print(f"{stage}: stopped at {result.iteration} of {target}; go on with "
                  f"`python tools/train_spiking.py resume={recipe_dir}`")
            return 0
    print(f"done: the spiking policy is {os.path.join(recipe_dir, 'readout')}")
    return 0
