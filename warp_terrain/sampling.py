"""Height sampling: terrain heights under a yaw-rotated point pattern for N envs in one launch.

Interpolation choice: bilinear between the four surrounding heightfield samples. legged_gym takes
the minimum of 3 neighbouring samples, which biases the scan downwards by up to one step edge;
bilinear is unbiased on slopes, continuous in the robot's position (no jumps as it moves by a
fraction of a cell) and equals the heightfield on every sample point. On step edges it gives the
same 0.1 m ramp that the physics heightfield (triangulated cells) has.

Off-map points: the continuous grid coordinate is clamped to [0, nx - 1] x [0, ny - 1] before
interpolating, so a point beyond the map reads the height of the nearest map edge point (the flat
border, 0 m, for a generated terrain).
"""

from __future__ import annotations

import numpy as np
import torch
import warp as wp

from .terrain import Terrain

DEFAULT_X_POINTS = tuple(np.round(np.linspace(-0.8, 0.8, 17), 4).tolist())
DEFAULT_Y_POINTS = tuple(np.round(np.linspace(-0.5, 0.5, 11), 4).tolist())


@wp.func
def bilinear_height(heights: wp.array2d(dtype=float), x: float, y: float, border: float, inv_hs: float) -> float:
    """Height at world (x, y): bilinear interpolation, grid coordinate clamped to the map."""
    nx = heights.shape[0]
    ny = heights.shape[1]
    fx = wp.clamp((x + border) * inv_hs, 0.0, float(nx - 1))
    fy = wp.clamp((y + border) * inv_hs, 0.0, float(ny - 1))
    i0 = wp.min(int(wp.floor(fx)), nx - 2)
    j0 = wp.min(int(wp.floor(fy)), ny - 2)
    tx = fx - float(i0)
    ty = fy - float(j0)
    a = heights[i0, j0] * (1.0 - tx) + heights[i0 + 1, j0] * tx
    b = heights[i0, j0 + 1] * (1.0 - tx) + heights[i0 + 1, j0 + 1] * tx
    return a * (1.0 - ty) + b * ty


@wp.kernel
def sample_heights_kernel(
    heights: wp.array2d(dtype=float),
    points: wp.array(dtype=wp.vec2),
    base_pos: wp.array2d(dtype=float),
    base_quat: wp.array2d(dtype=float),
    border: float,
    inv_hs: float,
    out: wp.array2d(dtype=float),
):
    """out[n, k]: height under body point k of env n, the pattern rotated by the base yaw only.

    One thread per (env, point). base_quat is xyzw (Newton / Warp order); only its yaw is used,
    yaw = atan2(2 (w z + x y), 1 - 2 (y^2 + z^2)), as legged_gym's quat_apply_yaw.
    """
    n, k = wp.tid()
    qx = base_quat[n, 0]
    qy = base_quat[n, 1]
    qz = base_quat[n, 2]
    qw = base_quat[n, 3]
    yaw = wp.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    c = wp.cos(yaw)
    s = wp.sin(yaw)
    p = points[k]
    x = base_pos[n, 0] + c * p[0] - s * p[1]
    y = base_pos[n, 1] + s * p[0] + c * p[1]
    out[n, k] = bilinear_height(heights, x, y, border, inv_hs)


@wp.kernel
def heights_at_kernel(
    heights: wp.array2d(dtype=float),
    xy: wp.array2d(dtype=float),
    border: float,
    inv_hs: float,
    out: wp.array(dtype=float),
):
    """out[m]: height at world point xy[m] (one thread per point)."""
    m = wp.tid()
    out[m] = bilinear_height(heights, xy[m, 0], xy[m, 1], border, inv_hs)


def _as_float32(t: torch.Tensor, name: str, shape_tail: int, device: torch.device) -> torch.Tensor:
    if t.dim() != 2 or t.shape[1] != shape_tail:
        raise ValueError(f"{name} must have shape (N, {shape_tail}), got {tuple(t.shape)}")
    if t.dtype != torch.float32 or t.device != device or t.stride(1) != 1:
        t = t.to(device=device, dtype=torch.float32).contiguous()
    return t


class HeightScanner:
    """Samples terrain heights under a body-frame point grid for `num_envs` envs at once.

    `sample(base_pos, base_quat)` launches one kernel and writes into a preallocated (N, K)
    tensor that it returns (the same tensor object every call). Inputs may be strided views
    (e.g. columns of a root-state tensor) as long as the last dimension is contiguous; the launch
    is recorded once and replayed while the inputs' memory stays the same (low Python overhead).
    Launches go to Warp's current stream of the device; Warp's own streams are blocking, so they
    are ordered with torch's default stream. If torch runs on another stream, call inside
    `wp.ScopedStream(wp.stream_from_torch())`.
    """

    def __init__(
        self,
        terrain: Terrain,
        num_envs: int,
        device: str | None = None,
        x_points: list[float] | tuple[float, ...] | None = None,
        y_points: list[float] | tuple[float, ...] | None = None,
    ):
        if num_envs <= 0:
            raise ValueError(f"HeightScanner.num_envs must be > 0, got {num_envs}")
        self.terrain = terrain
        self.num_envs = int(num_envs)
        self.wp_device = terrain.device if device is None else wp.get_device(device)
        if self.wp_device != terrain.device:
            raise ValueError(f"HeightScanner.device {self.wp_device} differs from the terrain's {terrain.device}")
        self.device = torch.device(wp.device_to_torch(self.wp_device))
        xs = np.asarray(DEFAULT_X_POINTS if x_points is None else x_points, dtype=np.float32)
        ys = np.asarray(DEFAULT_Y_POINTS if y_points is None else y_points, dtype=np.float32)
        if xs.size == 0 or ys.size == 0:
            raise ValueError("HeightScanner.x_points and y_points must be non-empty")
        gx, gy = np.meshgrid(xs, ys, indexing="ij")  # legged_gym order: x outer, y inner
        pts = np.stack([gx.ravel(), gy.ravel()], axis=1).astype(np.float32)
        self.num_points = pts.shape[0]
        self.points_body = torch.zeros((self.num_points, 3), dtype=torch.float32, device=self.device)
        self.points_body[:, :2] = torch.from_numpy(pts).to(self.device)
        self._points = wp.array(pts, dtype=wp.vec2, device=self.wp_device)
        self.out = torch.zeros((self.num_envs, self.num_points), dtype=torch.float32, device=self.device)
        self._out_wp = wp.from_torch(self.out, return_ctype=True)
        self._heights = terrain.heights
        self._border = float(terrain.border)
        self._inv_hs = 1.0 / float(terrain.horizontal_scale)
        self._launch = None
        self._launch_key = None
        self._launch_inputs = None

    def sample(self, base_pos: torch.Tensor, base_quat: torch.Tensor) -> torch.Tensor:
        """Heights (N, K) under the pattern placed at base_pos (N, 3) with the yaw of base_quat (N, 4, xyzw)."""
        if base_pos.shape[0] != self.num_envs or base_quat.shape[0] != self.num_envs:
            raise ValueError(
                f"sample expects {self.num_envs} envs, got base_pos {tuple(base_pos.shape)}, "
                f"base_quat {tuple(base_quat.shape)}"
            )
        pos = _as_float32(base_pos, "base_pos", 3, self.device)
        quat = _as_float32(base_quat, "base_quat", 4, self.device)
        # Replaying a recorded launch skips argument packing (most of the Python cost of a call);
        # it is rebuilt whenever the input memory (pointer or row stride) changes.
        key = (pos.data_ptr(), pos.stride(0), quat.data_ptr(), quat.stride(0))
        if key != self._launch_key:
            self._launch = wp.launch(
                sample_heights_kernel,
                dim=(self.num_envs, self.num_points),
                inputs=[
                    self._heights,
                    self._points,
                    wp.from_torch(pos, return_ctype=True),
                    wp.from_torch(quat, return_ctype=True),
                    self._border,
                    self._inv_hs,
                ],
                outputs=[self._out_wp],
                device=self.wp_device,
                record_cmd=True,
            )
            self._launch_key = key
            self._launch_inputs = (pos, quat)  # keep converted copies alive while the launch refers to them
        self._launch.launch()
        return self.out

    def heights_at(self, xy: torch.Tensor) -> torch.Tensor:
        """Heights (M,) at world points xy (M, 2); used for spawn heights and base height above terrain.

        Allocates its output (a fresh tensor each call): this is not meant for the per-step hot loop.
        """
        xy = _as_float32(xy, "xy", 2, self.device)
        m = xy.shape[0]
        out = torch.empty((m,), dtype=torch.float32, device=self.device)
        if m == 0:
            return out
        wp.launch(
            heights_at_kernel,
            dim=m,
            inputs=[self._heights, wp.from_torch(xy, return_ctype=True), self._border, self._inv_hs],
            outputs=[wp.from_torch(out, return_ctype=True)],
            device=self.wp_device,
        )
        return out
