"""A fully spiking policy in one command: `python tools/train_spiking.py task=anymal_c num_envs=4096`.

Runs three train.py stages one after the other in `<log_root>/<task>/<stamp>_<run_name or spiking>/`:
`teacher` (an MLP by PPO), `student` (a PopSAN distilled from it) and `readout` (PPO on the PopSAN's readout
alone: the spiking policy), the recipe of the shipped rough-terrain PopSANs (docs/benchmarks.md).
Options: `teacher_iterations=1000 student_iterations=100 readout_iterations=500` (the GPU defaults; 3 each on the
CPU). Every other `key=value` goes to all three stages (task, num_envs, device, seed, ppo.*, policy.*, task keys);
actor, teacher, init, init_std, policy.frozen and max_iterations are the recipe's own.
`resume=<recipe dir> [device=...] [<stage>_iterations=N]` skips the finished stages and resumes the unfinished
one from its last checkpoint (SIGTERM or Ctrl-C stops a stage with a checkpoint, as in train.py).
"""

from __future__ import annotations

import sys

import _bootstrap  # noqa: F401

from tasks.spiking_recipe import run


def main(argv: list[str]) -> int:
    if any(a in ("-h", "--help", "help") for a in argv):
        print(__doc__)
        return 0
    return run(argv)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
