"""Terrain benchmark: `python tools/profile.py terrain [num_envs=4096] [device=cuda:0] [reps=1000] [key=value ...]`.

Times (1) generating the full grid (the heightfield kernel alone, and a whole `Terrain(cfg)`
construction including host-side parameter draws and tile origins) and (2) one
`HeightScanner.sample` call for num_envs x 187 points, with CUDA events on a GPU and
perf_counter + wp.synchronize on the CPU, after warmup. Extra key=value pairs override TerrainCfg.
"""

from __future__ import annotations

import time

import torch
import warp as wp

from .config import cfg_from_overrides
from .sampling import HeightScanner
from .terrain import Terrain

EXTRAS = ("num_envs", "device", "reps", "warmup")


def _time_per_call(fn, device: wp.context.Device, reps: int, warmup: int) -> float:
    """Mean seconds per call of fn over `reps` back-to-back calls."""
    for _ in range(warmup):
        fn()
    wp.synchronize_device(device)
    if device.is_cuda:
        torch.cuda.synchronize()
        start, end = wp.Event(device, enable_timing=True), wp.Event(device, enable_timing=True)
        wp.record_event(start)
        for _ in range(reps):
            fn()
        wp.record_event(end)
        wp.synchronize_device(device)
        return wp.get_event_elapsed_time(start, end) / 1000.0 / reps
    t0 = time.perf_counter()
    for _ in range(reps):
        fn()
    wp.synchronize_device(device)
    return (time.perf_counter() - t0) / reps


def _fmt(seconds: float) -> str:
    return f"{seconds * 1e6:12.1f} us" if seconds < 1e-2 else f"{seconds * 1e3:12.2f} ms"


def main(argv: list[str]) -> int:
    try:
        cfg, extra = cfg_from_overrides(list(argv), extras=EXTRAS)
    except ValueError as exc:
        raise SystemExit(f"profile terrain: {exc}") from None
    wp.config.quiet = True
    wp.init()
    device = wp.get_device(extra.get("device", "cuda:0" if wp.is_cuda_available() else "cpu"))
    num_envs = int(extra.get("num_envs", 4096))
    reps = int(extra.get("reps", 1000 if device.is_cuda else 50))
    warmup = int(extra.get("warmup", 20))

    with wp.ScopedDevice(device):
        return _run(cfg, device, num_envs, reps, warmup)


def _run(cfg, device: wp.context.Device, num_envs: int, reps: int, warmup: int) -> int:
    name = device.name if device.is_cuda else "CPU"
    terrain = Terrain(cfg, device=device)  # also compiles / loads the kernels
    gen_reps = max(3, reps // 50)
    t_kernel = _time_per_call(terrain.generate, device, gen_reps, 2)
    t_build = _time_per_call(lambda: Terrain(cfg, device=device), device, max(2, gen_reps // 5), 1)

    scanner = HeightScanner(terrain, num_envs, device)
    tdev = scanner.device
    gen = torch.Generator(device="cpu").manual_seed(0)
    root = torch.zeros((num_envs, 13), dtype=torch.float32)
    root[:, 0] = torch.rand(num_envs, generator=gen) * cfg.num_rows * cfg.tile_length
    root[:, 1] = torch.rand(num_envs, generator=gen) * cfg.num_cols * cfg.tile_width
    yaw = torch.rand(num_envs, generator=gen) * 6.2831853
    root[:, 5] = torch.sin(0.5 * yaw)
    root[:, 6] = torch.cos(0.5 * yaw)
    root = root.to(tdev)
    pos, quat = root[:, 0:3], root[:, 3:7]  # strided views, as an env would pass them
    t_sample = _time_per_call(lambda: scanner.sample(pos, quat), device, reps, warmup)
    wall0 = time.perf_counter()
    for _ in range(reps):
        scanner.sample(pos, quat)
    t_host = (time.perf_counter() - wall0) / reps  # Python-side cost of a call (launches are async on GPU)
    wp.synchronize_device(device)

    rows = [
        (f"generate heights kernel ({terrain.nx}x{terrain.ny} samples, {cfg.num_rows}x{cfg.num_cols} tiles)", t_kernel),
        ("Terrain(cfg) construction (host draws + kernels + origins)", t_build),
        (f"HeightScanner.sample {num_envs} envs x {scanner.num_points} points", t_sample),
        ("  host-side time per sample() call (launch overhead)", t_host),
    ]
    timer = "CUDA events" if device.is_cuda else "perf_counter + wp.synchronize"
    print(f"warp_terrain benchmark on {name} ({device}), timer: {timer}, reps={reps}, warmup={warmup}")
    width = max(len(r[0]) for r in rows)
    print(f"{'what':<{width}}  {'per call':>15}")
    print("-" * (width + 17))
    for label, t in rows:
        print(f"{label:<{width}}  {_fmt(t):>15}")
    return 0
