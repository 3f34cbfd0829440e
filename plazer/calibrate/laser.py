"""Laser plane from laser lines seen on a flat target at two or more poses.

Each view is a laser-on image of a flat target whose plane is known in the camera frame - from a chessboard on
the target (solvePnP with the calibrated intrinsics) or a wall facing the camera at a measured distance.  The
line is extracted with the pipeline's own algorithm (:func:`plazer.model.process`), so the plane is fitted to
exactly the positions the device will later report; every position is back-projected onto its target plane, and
one plane is fitted through all the 3D points: RANSAC against stray returns, then a total-least-squares (SVD)
refit on the inliers.

Degeneracy: points of one pose lie on one line, and every plane through that line fits them.  The fit is only
determined when the lines of different poses are spread apart within the plane, so the set is refused when the
inlier points' spread across their main direction (second singular value, RMS) is below ``min_spread_m``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np

from .. import model
from ..camera import Camera, LaserPlane
from ..errors import ConfigError, FrameError

__all__ = [
    "TargetPlane",
    "LaserView",
    "LaserFit",
    "subtract_background",
    "extract_points",
    "fit_plane",
    "calibrate_laser",
    "residual_plot",
]

MIN_SPREAD_M = 0.02  # lines closer together than this cannot pin the plane's tilt about them to ~0.1 deg


@dataclass(frozen=True)
class TargetPlane:
    """A flat target in the camera frame: ``normal . X = offset`` (metres).

    ``board`` (R, t, extent) is set when the plane came from a chessboard: points on the printed squares are
    dropped, since a black square absorbs the laser and an edge crossing the line biases its centroid.
    """

    normal: tuple
    offset: float
    board: tuple | None = None  # (R 3x3, t 3, (xmin, ymin, xmax, ymax) in board metres)

    @classmethod
    def wall(cls, distance_m: float) -> TargetPlane:
        """A wall facing the camera squarely at ``distance_m`` along the optical axis."""
        if not (np.isfinite(distance_m) and distance_m > 0):
            raise ConfigError(f"wall distance must be > 0, got {distance_m}")
        return cls((0.0, 0.0, 1.0), float(distance_m))

    @classmethod
    def from_board(cls, r: np.ndarray, t: np.ndarray, pattern: tuple[int, int] | None = None,
                   square_m: float | None = None) -> TargetPlane:
        n = np.asarray(r)[:, 2]
        board = None
        if pattern is not None and square_m is not None:
            extent = (-square_m, -square_m, pattern[0] * square_m, pattern[1] * square_m)
            board = (np.asarray(r, float), np.asarray(t, float).reshape(3), extent)
        return cls(tuple(float(x) for x in n), float(n @ np.asarray(t).reshape(3)), board)


@dataclass
class LaserView:
    """One pose: the laser-on frame (RGB uint8), the optional laser-off frame, and the target plane."""

    name: str
    frame: np.ndarray
    target: TargetPlane
    background: np.ndarray | None = None


def subtract_background(frame: np.ndarray, background: np.ndarray | None) -> np.ndarray:
    """Laser-on minus laser-off, clipped at 0: removes ambient light before the pipeline sees the frame."""
    if background is None:
        return frame
    if background.shape != frame.shape:
        raise FrameError(f"background is {background.shape}, laser frame is {frame.shape}")
    return cv2.subtract(frame, background)


def extract_points(camera: Camera, view: LaserView, config: model.Config | None = None,
                   process: Callable[[np.ndarray, model.Config], model.Positions] | None = None
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Pipeline positions of one view -> (pixels (N, 2), 3D points on the target plane (N, 3)).

    ``process`` runs the pipeline (default the model; a device gives the same positions bit for bit).
    """
    frame = subtract_background(model.check_frame(view.frame), view.background)
    h, w = frame.shape[:2]
    if (w, h) != (camera.width, camera.height):
        raise FrameError(f"{view.name}: frame is {w}x{h}, the camera calibration is {camera.width}x{camera.height}")
    rows = (process or model.process)(frame, config or model.Config()).column_rows()
    cols = np.flatnonzero(np.isfinite(rows))
    px = np.stack([cols.astype(np.float64), rows[cols]], axis=1)
    if not len(px):
        return px, np.zeros((0, 3))
    rays = camera.rays(px)
    n = np.asarray(view.target.normal)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = view.target.offset / (rays @ n)
    pts = rays * s[:, None]
    keep = np.isfinite(s) & (s > 0)
    if view.target.board is not None:
        r, t, (x0, y0, x1, y1) = view.target.board
        b = (pts - t) @ r  # board coordinates
        keep &= ~((b[:, 0] > x0) & (b[:, 0] < x1) & (b[:, 1] > y0) & (b[:, 1] < y1))
    return px[keep], pts[keep]


@dataclass
class LaserFit:
    """The fitted plane and the evidence for it."""

    laser: LaserPlane
    residual_rms_mm: float  # inliers, perpendicular distance to the plane
    residual_max_mm: float
    inliers: int
    outliers: int
    spread_mm: float  # RMS spread of the inliers across the lines (the degeneracy measure)
    tilt_sigma_deg: float  # 1-sigma uncertainty of the normal from the residuals and the spread
    per_view: dict = field(default_factory=dict)  # name -> {"points", "inliers", "rms_mm"}
    points: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 3)))
    view_index: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0, int))
    inlier_mask: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0, bool))
    residuals_m: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))

    def summary(self) -> dict:
        return {
            "normal": list(self.laser.normal), "offset_m": self.laser.offset, "origin": list(self.laser.origin),
            "residual_rms_mm": self.residual_rms_mm, "residual_max_mm": self.residual_max_mm,
            "inliers": self.inliers, "outliers": self.outliers, "spread_mm": self.spread_mm,
            "tilt_sigma_deg": self.tilt_sigma_deg, "per_view": self.per_view,
        }


def _svd_plane(pts: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    c = pts.mean(axis=0)
    _, s, vt = np.linalg.svd(pts - c, full_matrices=False)
    n = vt[2]
    return n, float(n @ c), s / np.sqrt(len(pts))


def fit_plane(points: np.ndarray, view_index: np.ndarray, *, names: Sequence[str] | None = None,
              inlier_mm: float = 2.0, iterations: int = 300, min_spread_m: float = MIN_SPREAD_M,
              origin_hint: Sequence[float] = (0.0, 0.0, 0.0), seed: int = 0) -> LaserFit:
    """RANSAC + SVD plane through 3D laser points of several poses; refuses degenerate pose sets."""
    pts = np.asarray(points, np.float64).reshape(-1, 3)
    vi = np.asarray(view_index, int).reshape(-1)
    n_views = len(names) if names is not None else (int(vi.max()) + 1 if len(vi) else 0)
    names = list(names) if names is not None else [f"view{i + 1}" for i in range(n_views)]
    poses_with_points = sorted(set(vi.tolist()))
    if len(poses_with_points) < 2:
        raise ConfigError(
            f"laser line found at {len(poses_with_points)} target pose(s), need at least 2: one line fixes the "
            "plane only up to a rotation about it - add views with the target nearer/farther"
        )
    thr = inlier_mm * 1e-3
    rng = np.random.default_rng(seed)
    best = None
    by_view = {v: np.flatnonzero(vi == v) for v in poses_with_points}
    for _ in range(iterations):
        # Two points from one pose and one from another: three points of one line would be collinear.
        va, vb = rng.choice(poses_with_points, 2, replace=False)
        i1, i2 = rng.choice(by_view[va], 2, replace=len(by_view[va]) < 2)
        i3 = rng.choice(by_view[vb])
        a, b, c = pts[i1], pts[i2], pts[i3]
        n = np.cross(b - a, c - a)
        if np.linalg.norm(n) < 1e-12:
            continue
        n /= np.linalg.norm(n)
        count = int(np.count_nonzero(np.abs(pts @ n - n @ a) < thr))
        if best is None or count > best[0]:
            best = (count, n, float(n @ a))
    if best is None:
        raise ConfigError("laser points are all collinear; no plane can be fitted")
    _, n, d = best
    inl = np.abs(pts @ n - d) < thr
    for _ in range(3):  # refit, re-select: converges in one or two rounds
        if inl.sum() < 3:
            break
        n, d, _ = _svd_plane(pts[inl])
        inl = np.abs(pts @ n - d) < thr
    if inl.sum() < 3:
        raise ConfigError("fewer than 3 laser points agree on one plane; check the target poses")
    n, d, sv = _svd_plane(pts[inl])
    inl_views = sorted(set(vi[inl].tolist()))
    spread = float(sv[1])
    if len(inl_views) < 2 or spread < min_spread_m:
        raise ConfigError(
            f"laser lines of the {len(inl_views)} usable pose(s) are nearly collinear (spread {spread * 1e3:.1f} mm "
            f"across the line, need >= {min_spread_m * 1e3:.0f} mm): poses that barely differ cannot fix the "
            "plane's tilt - move the target nearer/farther between views"
        )
    # Orient the normal towards +y (the laser sits below the camera in the usual mount) for a stable sign.
    if n[1] < 0 or (n[1] == 0 and n[2] < 0):
        n, d = -n, -d
    res = pts @ n - d
    o = np.asarray(origin_hint, float)
    origin = o - (n @ o - d) * n  # the fan's apex is not observable here; the hint is projected onto the plane
    laser = LaserPlane(normal=tuple(n), offset=d, origin=tuple(origin))
    rms = float(np.sqrt(np.mean(res[inl] ** 2)))
    tilt_sigma = float(np.degrees(rms / (spread * np.sqrt(inl.sum()))))
    per_view = {}
    for v in range(n_views):
        m = vi == v
        mi = m & inl
        per_view[names[v]] = {
            "points": int(m.sum()), "inliers": int(mi.sum()),
            "rms_mm": float(np.sqrt(np.mean(res[mi] ** 2)) * 1e3) if mi.any() else None,
        }
    return LaserFit(
        laser=laser, residual_rms_mm=rms * 1e3, residual_max_mm=float(np.abs(res[inl]).max() * 1e3),
        inliers=int(inl.sum()), outliers=int((~inl).sum()), spread_mm=spread * 1e3, tilt_sigma_deg=tilt_sigma,
        per_view=per_view, points=pts, view_index=vi, inlier_mask=inl, residuals_m=res,
    )


def calibrate_laser(camera: Camera, views: Sequence[LaserView], config: model.Config | None = None, *,
                    progress: Callable | None = None,
                    process: Callable[[np.ndarray, model.Config], model.Positions] | None = None,
                    **fit_kw: object) -> LaserFit:
    """Extract every view's line with the pipeline, back-project it, fit the plane."""
    if not views:
        raise ConfigError("no laser views given")
    all_pts, all_vi = [], []
    it = progress(views) if progress else views
    for i, v in enumerate(it):
        _, pts = extract_points(camera, v, config, process)
        all_pts.append(pts)
        all_vi.append(np.full(len(pts), i))
    return fit_plane(np.concatenate(all_pts), np.concatenate(all_vi), names=[v.name for v in views], **fit_kw)


def residual_plot(fit: LaserFit, size: tuple[int, int] = (800, 360)) -> np.ndarray:
    """RGB picture: every point's signed distance to the fitted plane (mm), points grouped and coloured by pose."""
    w, h = size
    img = np.full((h, w, 3), 255, np.uint8)
    left, right, top, bottom = 60, 10, 28, 30
    res = fit.residuals_m * 1e3
    lim = max(0.05, float(np.percentile(np.abs(res[fit.inlier_mask]), 99.5)) * 1.5 if fit.inliers else 1.0)
    n = len(res)

    def ymap(r: np.ndarray) -> np.ndarray:
        return (top + (h - top - bottom) * (0.5 - np.clip(r, -lim, lim) / (2 * lim))).astype(int)

    cv2.line(img, (left, int(ymap(np.array(0.0)))), (w - right, int(ymap(np.array(0.0)))), (150, 150, 150), 1)
    cv2.rectangle(img, (left, top), (w - right, h - bottom), (0, 0, 0), 1)
    palette = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189), (140, 86, 75),
               (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207)]
    xs = left + (np.arange(n) + 0.5) * (w - left - right) / max(n, 1)
    ys = ymap(res)
    for i in range(n):
        col = palette[fit.view_index[i] % len(palette)] if fit.inlier_mask[i] else (0, 0, 0)
        cv2.circle(img, (int(xs[i]), int(ys[i])), 1, col, -1)
    for val in (-lim, 0.0, lim):
        cv2.putText(img, f"{val:+.2f}", (4, int(ymap(np.array(val))) + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4,
                    (0, 0, 0), 1, cv2.LINE_AA)
    title = (f"laser plane residual (mm) per point, coloured by pose; rms {fit.residual_rms_mm:.3f} mm, "
             f"{fit.inliers} inliers, {fit.outliers} outliers (black)")
    cv2.putText(img, title, (left, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(img, "points (pose by pose, column order)", (left, h - 10), cv2.FONT_HERSHEY_SIMPLEX, 0.4,
                (0, 0, 0), 1, cv2.LINE_AA)
    return img
