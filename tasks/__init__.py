"""Legged locomotion tasks on Newton (SolverMuJoCo) behind rsl-rl's VecEnv interface.

    import tasks
    env = tasks.make("a1_flat", num_envs=4096, device="cuda:0", **{"rewards.torques": -2e-4})
    obs = env.get_observations()                  # TensorDict: "policy" (N, 48), "critic" (N, 54)
    obs, rew, done, extras = env.step(actions)     # extras: "time_outs", "log"
    tasks.list()                                   # ['a1', 'a1_flat']

`import tasks` does not import Newton; `make` does.
"""

from . import a1, anymal, cassie, humanoid  # noqa: F401 - register the tasks
from .config import LocomotionCfg
from .registry import get_cfg, list, make, register  # noqa: A004

__all__ = ["LocomotionCfg", "LocomotionEnv", "get_cfg", "list", "make", "register"]


def __getattr__(name: str):
    if name == "LocomotionEnv":
        from .env import LocomotionEnv  # noqa: PLC0415

        return LocomotionEnv
    raise AttributeError(f"module 'tasks' has no attribute {name!r}")
