"""Terrain pictures and exports.

    python tools/terrain.py preview out.png [key=value ...]   shaded height image, types x levels, labelled
    python tools/terrain.py usd out.usda [key=value ...]      terrain mesh for any USD viewer (.usdc: binary)

key=value overrides any TerrainCfg field (num_rows=4 num_cols=6 seed=3 curriculum=false
proportions=stairs_up:1,fractal:1 ...) plus device=cpu|cuda:0, keep_border=1.0 (metres of flat
border kept), stride=1 (USD: every stride-th sample) and dpi=150 (PNG).
"""

from __future__ import annotations

import os
import sys

import _bootstrap  # noqa: F401

EXTRAS = ("device", "keep_border", "stride", "dpi")
COMMANDS = ("preview", "usd")


def main(argv: list[str]) -> int:
    if argv and argv[0] in ("-h", "--help"):
        print(__doc__)
        return 0
    if len(argv) < 2 or argv[0] not in COMMANDS:
        print(__doc__)
        what = ("no command" if not argv else f"unknown command {argv[0]!r}" if argv[0] not in COMMANDS
                else "no output path")
        print(f"terrain.py: error: {what}; usage above", file=sys.stderr)
        return 2
    import warp as wp

    from warp_terrain import Terrain
    from warp_terrain.config import cfg_from_overrides
    from warp_terrain.export import render_preview, write_usd

    command, path = argv[0], argv[1]
    try:
        cfg, extra = cfg_from_overrides(argv[2:], extras=EXTRAS)
    except ValueError as exc:
        print(f"terrain.py: error: {exc}", file=sys.stderr)
        return 2
    wp.config.quiet = True
    terrain = Terrain(cfg, device=extra.get("device", "cpu"))
    keep = float(extra.get("keep_border", 1.0))
    if command == "preview":
        render_preview(terrain, path, keep_border=keep, dpi=int(extra.get("dpi", 150)))
        print(f"wrote {path}: {terrain!r}")
    else:
        nv, nf = write_usd(terrain, path, stride=int(extra.get("stride", 1)), keep_border=keep)
        print(f"wrote {path}: {nv} vertices, {nf} triangles; {terrain!r}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
