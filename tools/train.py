"""Train a locomotion policy: `python tools/train.py task=a1_flat num_envs=4096 actor=popsan`.

Every argument is `key=value` (OmegaConf syntax): training keys (task, num_envs, actor, timesteps, seed,
max_iterations, device, policy_hz, run_name, resume, save_interval, ppo.*, policy.*) and any dotted key
of the task config (rewards.torques=-2e-4, commands.ranges.lin_vel_x=[0,1], ...). `--help` lists all
keys with their defaults. `resume=<run dir or checkpoint>` continues a run with its saved config
(only max_iterations and device may change; `fresh_optimizer=true` continues a shipped policy, which has no
optimizer state, with a new Adam). `teacher=<run>` distils the actor from a trained one (DAgger,
rsl-rl's Distillation); `init=<checkpoint>` starts PPO from a checkpoint's actor and critic; `amp.motion=<motion
.npz>` adds AMP's style reward (tools/record_motion.py, tools/import_motion.py write motion files). SIGTERM or Ctrl-C stops after the running iteration with a
checkpoint (a second Ctrl-C interrupts at once).
"""

from __future__ import annotations

import sys

import _bootstrap  # noqa: F401

from tasks.cli import describe_keys
from tasks.train_run import train_run


def main(argv: list[str]) -> int:
    if any(a in ("-h", "--help", "help") for a in argv):
        print(__doc__)
        print(describe_keys())
        return 0
    return train_run(argv).rc


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
