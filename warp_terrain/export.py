"""Pictures and meshes of a terrain: a labelled shaded-height PNG (matplotlib) and a USD mesh (pxr).

Both work on a host copy of the heightfield; they are tools for looking at a map, not part of
the simulation loop.
"""

from __future__ import annotations

import numpy as np

from .terrain import Terrain


def cropped_heights(terrain: Terrain, keep_border: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Heights (nx', ny') with all but `keep_border` metres of the flat border cut off, and their world x, y."""
    h = terrain.heights_numpy()
    x, y = terrain.sample_xy()
    if terrain.is_plane:
        return h, x, y
    cut = max(0, int(round((terrain.border - max(keep_border, 0.0)) / terrain.horizontal_scale)))
    cut = min(cut, (h.shape[0] - 2) // 2, (h.shape[1] - 2) // 2)
    sx = slice(cut, h.shape[0] - cut)
    sy = slice(cut, h.shape[1] - cut)
    return h[sx, sy], x[sx], y[sy]


def heightfield_mesh(heights: np.ndarray, x: np.ndarray, y: np.ndarray, stride: int = 1):
    """A triangle mesh of a heightfield: vertices (V, 3) float32 and triangle indices (F, 3) int32.

    Every `stride`-th sample becomes a vertex (the last row / column are always kept); each grid
    cell is split into two triangles, counter-clockwise seen from above (normals point up).
    """
    stride = max(1, int(stride))
    ii = np.unique(np.r_[np.arange(0, heights.shape[0], stride), heights.shape[0] - 1])
    jj = np.unique(np.r_[np.arange(0, heights.shape[1], stride), heights.shape[1] - 1])
    h = heights[np.ix_(ii, jj)]
    gx, gy = np.meshgrid(x[ii], y[jj], indexing="ij")
    vertices = np.stack([gx, gy, h], axis=-1).reshape(-1, 3).astype(np.float32)
    n, m = len(ii), len(jj)
    idx = np.arange(n * m).reshape(n, m)
    a, b = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel()  # (i, j), (i + 1, j)
    c, d = idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()  # (i + 1, j + 1), (i, j + 1)
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)]).astype(np.int32)
    return vertices, faces


def write_usd(terrain: Terrain, path: str, stride: int = 1, keep_border: float = 1.0) -> tuple[int, int]:
    """Write the terrain as a UsdGeom.Mesh at /Terrain/Mesh (z up, metres); returns (vertices, triangles)."""
    from pxr import Gf, Usd, UsdGeom, Vt

    h, x, y = cropped_heights(terrain, keep_border)
    vertices, faces = heightfield_mesh(h, x, y, stride)
    stage = Usd.Stage.CreateNew(path)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    root = UsdGeom.Xform.Define(stage, "/Terrain")
    stage.SetDefaultPrim(root.GetPrim())
    mesh = UsdGeom.Mesh.Define(stage, "/Terrain/Mesh")
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(vertices))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(faces), 3, dtype=np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(faces.ravel()))
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    mesh.CreateDisplayColorAttr([Gf.Vec3f(0.55, 0.55, 0.5)])
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    mesh.CreateExtentAttr([Gf.Vec3f(*map(float, lo)), Gf.Vec3f(*map(float, hi))])
    stage.GetRootLayer().Save()
    return len(vertices), len(faces)


def render_preview(terrain: Terrain, path: str, keep_border: float = 1.0, dpi: int = 150) -> None:
    """Save a hill-shaded height image of the map: types (columns) left to right, levels (rows) bottom to top."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LightSource

    h, x, y = cropped_heights(terrain, keep_border)
    ls = LightSource(azdeg=315, altdeg=45)
    # image rows = x (levels, drawn upwards), image columns = y (types)
    shaded = ls.shade(h, cmap=plt.get_cmap("terrain"), vert_exag=3.0, dx=terrain.horizontal_scale,
                      dy=terrain.horizontal_scale, blend_mode="soft")  # fmt: skip
    extent = (y[0], y[-1], x[0], x[-1])
    aspect_w = max(4.0, min(24.0, 0.9 * terrain.num_cols + 2.0))
    aspect_h = max(3.0, min(18.0, aspect_w * (x[-1] - x[0]) / max(y[-1] - y[0], 1e-6) + 1.5))
    fig, ax = plt.subplots(figsize=(aspect_w, aspect_h))
    ax.imshow(shaded, origin="lower", extent=extent, interpolation="nearest")
    if not terrain.is_plane:
        cols = (np.arange(terrain.num_cols) + 0.5) * terrain.tile_width
        rows = (np.arange(terrain.num_rows) + 0.5) * terrain.tile_length
        ax.set_xticks(cols, terrain.tile_types, rotation=60, ha="right", fontsize=8)
        d = terrain.tile_difficulty
        if terrain.cfg.curriculum:
            labels = [f"level {r}\nd={d[r, 0]:.2f}" for r in range(terrain.num_rows)]
        else:
            labels = [f"level {r}\n(random d)" for r in range(terrain.num_rows)]
        ax.set_yticks(rows, labels, fontsize=7)
        for r in range(terrain.num_rows + 1):
            ax.axhline(r * terrain.tile_length, color="k", lw=0.3, alpha=0.5)
        for c in range(terrain.num_cols + 1):
            ax.axvline(c * terrain.tile_width, color="k", lw=0.3, alpha=0.5)
    ax.set_xlabel("y [m] (columns: terrain types)")
    ax.set_ylabel("x [m] (rows: difficulty levels)")
    ax.set_title(f"{terrain!r}\nheights {h.min():+.2f} .. {h.max():+.2f} m", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
