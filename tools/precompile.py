"""Compile a task's CUDA kernels ahead of time: `python tools/precompile.py task=a1[,humanoid] num_envs=4096 arch=90`.

Runs without a GPU. Set `WARP_CACHE_PATH` to the cache folder to fill (and point the GPU machine's
`WARP_CACHE_PATH` at a copy of it). See `tasks/precompile.py`.
"""

import sys

import _bootstrap  # noqa: F401

from tasks.precompile import main

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
