"""tools/profile.py and tools/precompile.py: bad arguments end in one line naming them, `--help` lists the options.

Every subcommand parses its own arguments; these are the ones that build a task or terrain config from them, where
an unknown task or key used to surface as a traceback from deep inside the config code.
"""

from __future__ import annotations

import importlib
import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.mark.parametrize(
    "module, argv, named",
    [
        ("tasks.benchmark", ["num_envs=2", "bogus=1"], "unknown override key 'bogus'"),
        ("tasks.benchmark", ["task=a2"], "unknown task 'a2'"),
        ("tasks.benchmark", ["sim.use_cuda_graph=3.5"], "'sim.use_cuda_graph' expects a bool"),
        ("tasks.benchmark", ["sim.decimation=0"], "sim.decimation must be an int >= 1"),
        ("tasks.precompile", ["task=a1,zzz"], "unknown task 'zzz'"),
        ("tasks.train_benchmark", ["bogus=1"], "unknown key 'bogus'"),
        ("warp_terrain.benchmark", ["bogus=1"], "unknown option 'bogus'"),
        ("warp_snn.benchmark", ["bogus=1"], "unknown option 'bogus=1'"),
    ],
)
def test_bad_arguments_exit_with_one_line_naming_them(module, argv, named):
    with pytest.raises(SystemExit) as exc:
        importlib.import_module(module).main(argv)
    message = str(exc.value.code)
    assert named in message and "\n" not in message


def _profile(*argv):
    return subprocess.run([sys.executable, os.path.join(ROOT, "tools", "profile.py"), *argv], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)


def test_dispatcher_help_and_errors():
    shown = _profile("env", "--help")
    assert shown.returncode == 0 and "Env throughput" in shown.stdout and "num_envs" in shown.stdout
    refused = _profile("train", "task=a1", "bogus=1")
    assert refused.returncode != 0 and "Traceback" not in refused.stderr
    assert "profile train: unknown key 'bogus'" in refused.stderr


def test_bool_overrides_read_as_train_py_reads_them():
    """`sim.use_cuda_graph=false` / `=true` / `=True` are booleans for the tools parsed by `parse_options`
    (profile env, precompile), as for tools/train.py; other words stay strings."""
    from tasks.benchmark import parse_options

    opts, overrides = parse_options(["steps=5", "sim.use_cuda_graph=false", "sim.reduce_contacts=True",
                                     "sim.analytic_sphere_contacts=true", "sim.contacts=newton"], {"steps": 1})
    assert opts == {"steps": 5}
    assert overrides == {"sim.use_cuda_graph": False, "sim.reduce_contacts": True,
                         "sim.analytic_sphere_contacts": True, "sim.contacts": "newton"}
    _, overrides = parse_options(["sim.analytic_sphere_contacts=null", "sim.njmax=null"], {})
    assert overrides == {"sim.analytic_sphere_contacts": None, "sim.njmax": None}  # OmegaConf's null


def test_the_closed_form_sphere_switch_takes_true_false_or_null():
    """`sim.analytic_sphere_contacts`: None (closed form wherever Newton's pipeline meets a heightfield, the
    default), True (required) or False; a word that is none of these is refused naming the key."""
    import tasks

    assert tasks.get_cfg("a1").sim.analytic_sphere_contacts is None
    for value in (True, False, None):
        assert tasks.get_cfg("a1", **{"sim.analytic_sphere_contacts": value}).sim.analytic_sphere_contacts is value
    with pytest.raises((TypeError, ValueError), match="analytic_sphere_contacts"):
        tasks.get_cfg("a1", **{"sim.analytic_sphere_contacts": "sometimes"})
    cfg = tasks.get_cfg("a1", **{"sim.analytic_sphere_contacts": True})
    tasks.registry.apply_overrides(cfg, {"sim.analytic_sphere_contacts": None})  # back to the default over True
    assert cfg.sim.analytic_sphere_contacts is None


def test_overrides_of_none_valued_fields_and_nulls_follow_the_declared_type():
    """A field that is None now (`sim.njmax: int | None`) takes its declared type, an integral float as an int;
    null goes only where the type admits None."""
    import tasks

    assert tasks.get_cfg("a1", **{"sim.njmax": 300.0}).sim.njmax == 300
    for key, value, message in (("sim.njmax", "abc", "'sim.njmax' expects int or null"),
                                ("sim.njmax", 3.5, "'sim.njmax' expects int or null"),
                                ("sim.njmax", True, "'sim.njmax' expects int or null"),
                                ("sim.nconmax", None, "'sim.nconmax' expects int, got null")):
        with pytest.raises(TypeError, match=message):
            tasks.get_cfg("a1", **{key: value})
