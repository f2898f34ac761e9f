"""Robot file lookup and the URDF fixes Newton needs.

The asset root is, in order: the `WARP_SNN_ASSETS` environment variable (a folder laid out like
example-robot-data's `robots/` folder, e.g. `$WARP_SNN_ASSETS/a1_description/urdf/a1.urdf`), else
the `robots/` folder of the installed pip package named in the task's `AssetCfg`.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

from .config import AssetCfg

ASSETS_ENV_VAR = "WARP_SNN_ASSETS"


def asset_root(cfg: AssetCfg) -> Path:
    """Folder that asset paths are relative to."""
    override = os.environ.get(ASSETS_ENV_VAR)
    if override:
        return Path(override).expanduser()
    from importlib.metadata import PackageNotFoundError, distribution  # noqa: PLC0415

    try:
        return Path(str(distribution(cfg.package).locate_file(cfg.package_subdir)))
    except PackageNotFoundError as err:
        raise FileNotFoundError(
            f"robot assets: package {cfg.package!r} is not installed; install it "
            f"(pip install {cfg.package}) or set {ASSETS_ENV_VAR} to a folder with the same layout"
        ) from err


def urdf_path(cfg: AssetCfg) -> Path:
    """Absolute path of the task's URDF; FileNotFoundError naming where it looked if missing."""
    path = Path(cfg.urdf)
    if not path.is_absolute():
        path = asset_root(cfg) / path
    if not path.is_file():
        source = f"${ASSETS_ENV_VAR}" if os.environ.get(ASSETS_ENV_VAR) else f"package {cfg.package!r}"
        raise FileNotFoundError(f"robot file {cfg.urdf!r} not found at {path} (asset root from {source})")
    return path


def load_urdf_xml(cfg: AssetCfg) -> str:
    """URDF text ready for `ModelBuilder.add_urdf`: visuals removed, `package://` URIs made absolute.

    Visual meshes are `.dae` files that Newton would still parse (and need trimesh for) even with
    `hide_visuals=True`; the collision shapes of the supported robots are primitives.
    """
    path = urdf_path(cfg)
    root = ET.parse(path).getroot()
    for link in root.iter("link"):
        for visual in link.findall("visual"):
            link.remove(visual)
    robots_dir = asset_root(cfg)
    for mesh in root.iter("mesh"):
        uri = mesh.get("filename", "")
        if uri.startswith("package://"):
            # package://<pkg>/robots/<robot>/... -> <asset root>/<robot>/...
            rest = uri[len("package://") :].split("/", 1)[-1]
            rest = rest[len("robots/") :] if rest.startswith("robots/") else rest
            mesh.set("filename", str(robots_dir / rest))
    return ET.tostring(root, encoding="unicode")
