"""From per-column laser rows to ranges and 3D points.

Two models turn the pipeline's sub-pixel rows into distances:

* :class:`Triangulator`, the calibrated one: each position becomes an undistorted normalised camera ray
  (``Camera.rays``, i.e. ``cv2.undistortPoints`` on the points only - never on the image) that is intersected
  with the laser plane;
* :class:`WallModel`, the original design's one-angle model (chrisspen/laser-range-finder):
  ``pfc = |row - height/2|``, ``theta = rpc * pfc + ro``, ``D = h / tan(theta)``, fitted on a wall.

Both return a :class:`RangeScan`.  Conventions follow ROS's ``LaserScan``: metres; ``+inf`` where the column
has no return (the pipeline's sentinel); ``NaN`` where there was a position but no valid range (a ray parallel
to the laser plane or meeting it behind the camera, an angle outside the model's domain).
:func:`evaluate` compares a scan with a rendered scene's :class:`~plazer.scene.Truth`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import spec
from .camera import Camera, LaserPlane
from .errors import ConfigError
from .model import Positions

__all__ = ["RangeScan", "Triangulator", "WallModel", "evaluate", "reflection_bias", "rows_from"]


def rows_from(positions: Positions | np.ndarray) -> np.ndarray:
    """Float pixel rows per column (NaN = no return) from :class:`Positions`, Q10.6 uint16 or float rows."""
    if isinstance(positions, Positions):
        return positions.column_rows()
    a = np.asarray(positions)
    if a.ndim != 1:
        raise ConfigError(f"positions must be one value per column (1-D), got shape {a.shape}")
    if a.dtype == np.uint16:
        out = a.astype(np.float64) / spec.POS_SCALE
        out[a == spec.POS_NO_RETURN] = np.nan
        return out
    if not np.issubdtype(a.dtype, np.number):
        raise ConfigError(f"positions must be numeric, got dtype {a.dtype}")
    return a.astype(np.float64)


@dataclass
class RangeScan:
    """One scan: per image column its row, 3D point (camera frame) and ranges.

    ``range_camera`` is measured from the camera centre, ``range_laser`` from the laser origin.  ``points`` is
    NaN wherever the range is not finite.
    """

    columns: np.ndarray  # float64 pixel column of each entry (0..width-1)
    rows: np.ndarray  # float64 pixel row, NaN for no return
    points: np.ndarray  # (N, 3) metres
    range_camera: np.ndarray
    range_laser: np.ndarray

    @property
    def returned(self) -> np.ndarray:
        """Columns whose range is a number (a return with a valid range)."""
        return np.isfinite(self.range_camera)

    @property
    def no_return(self) -> np.ndarray:
        return np.isposinf(self.range_camera)

    def __len__(self) -> int:
        return len(self.columns)


def _finish(columns: np.ndarray, rows: np.ndarray, points: np.ndarray, origin: np.ndarray) -> RangeScan:
    no_ret = np.isnan(rows)
    valid = np.all(np.isfinite(points), axis=1) & ~no_ret
    points = np.where(valid[:, None], points, np.nan)
    rc = np.linalg.norm(points, axis=1)
    rl = np.linalg.norm(points - origin, axis=1)
    rc[no_ret] = np.inf
    rl[no_ret] = np.inf
    return RangeScan(columns=columns, rows=rows, points=points, range_camera=rc, range_laser=rl)


class Triangulator:
    """Calibrated triangulation: camera ray through each (column, row) meets the laser plane."""

    def __init__(self, camera: Camera, laser: LaserPlane) -> None:
        if not isinstance(camera, Camera) or not isinstance(laser, LaserPlane):
            raise ConfigError("Triangulator needs a plazer.camera.Camera and a plazer.camera.LaserPlane")
        self.camera = camera
        self.laser = laser

    def scan(self, positions: Positions | np.ndarray, columns: np.ndarray | None = None) -> RangeScan:
        """Range every column; ``positions`` holds one row per image column (or per entry of ``columns``)."""
        rows = rows_from(positions)
        if columns is None:
            if len(rows) != self.camera.width:
                raise ConfigError(f"got {len(rows)} column positions for a camera {self.camera.width} pixels wide")
            columns = np.arange(len(rows), dtype=np.float64)
        columns = np.asarray(columns, dtype=np.float64)
        if columns.shape != rows.shape:
            raise ConfigError(f"columns {columns.shape} and positions {rows.shape} differ in shape")
        pts = np.full((len(rows), 3), np.nan)
        ok = np.isfinite(rows)
        if ok.any():
            rays = self.camera.rays(np.stack([columns[ok], rows[ok]], axis=1))
            pts[ok] = self.laser.intersect(rays)
        return _finish(columns, rows, pts, np.asarray(self.laser.origin))


@dataclass(frozen=True)
class WallModel:
    """The original one-angle model: the laser's angle below the optical axis grows linearly with the row.

    ``h`` (m) is the laser's offset from the camera, ``height`` the image height in pixels; ``D`` is the
    distance along the optical axis.  With a ``camera``, each column's point lies on that column's ray at depth
    ``D`` (so ranges and points are comparable with :class:`Triangulator`); without one the model only knows
    depth, so points are ``(nan, nan, D)`` and both ranges equal ``D``.
    """

    rpc: float
    ro: float
    h: float
    height: int
    camera: Camera | None = None

    def __post_init__(self) -> None:
        if not all(math.isfinite(x) for x in (self.rpc, self.ro, self.h)):
            raise ConfigError(f"wall model parameters must be finite, got rpc={self.rpc} ro={self.ro} h={self.h}")
        if self.h == 0:
            raise ConfigError("wall model needs a non-zero laser offset h")
        if not (isinstance(self.height, int) and self.height > 0):
            raise ConfigError(f"image height must be a positive integer, got {self.height!r}")
        if self.camera is not None and self.camera.height != self.height:
            raise ConfigError(f"camera is {self.camera.height} rows high but the model was fitted for {self.height}")

    @classmethod
    def fit(cls, rows: np.ndarray, distances: np.ndarray, h: float, height: int,
            camera: Camera | None = None) -> WallModel:
        """Least-squares line through ``(pfc, atan(h / D))``, the upstream calibration."""
        rows = np.asarray(rows, dtype=np.float64)
        distances = np.asarray(distances, dtype=np.float64)
        ok = np.isfinite(rows) & np.isfinite(distances) & (distances > 0)
        if ok.sum() < 2:
            raise ConfigError("the wall model needs at least two (row, distance) pairs to fit")
        pfc = np.abs(rows[ok] - height / 2.0)
        if np.ptp(pfc) == 0:
            raise ConfigError("all fit points have the same row; the wall model's slope is undetermined")
        theta = np.arctan(h / distances[ok])
        rpc, ro = np.polyfit(pfc, theta, 1)
        return cls(rpc=float(rpc), ro=float(ro), h=float(h), height=int(height), camera=camera)

    def distance(self, rows: np.ndarray) -> np.ndarray:
        """``D = h / tan(rpc * |row - height/2| + ro)``; NaN where theta is outside (0, pi/2)."""
        rows = np.asarray(rows, dtype=np.float64)
        theta = self.rpc * np.abs(rows - self.height / 2.0) + self.ro
        with np.errstate(divide="ignore", invalid="ignore"):
            d = self.h / np.tan(theta)
        return np.where((theta > 0) & (theta < math.pi / 2), d, np.nan)

    def scan(self, positions: Positions | np.ndarray, columns: np.ndarray | None = None) -> RangeScan:
        rows = rows_from(positions)
        columns = np.arange(len(rows), dtype=np.float64) if columns is None else np.asarray(columns, float)
        if columns.shape != rows.shape:
            raise ConfigError(f"columns {columns.shape} and positions {rows.shape} differ in shape")
        d = self.distance(rows)
        if self.camera is not None:
            if len(rows) != self.camera.width and columns.max(initial=0) >= self.camera.width:
                raise ConfigError("columns exceed the camera's width")
            rays = self.camera.rays(np.stack([columns, np.nan_to_num(rows)], axis=1))
            pts = rays * d[:, None]
        else:
            pts = np.stack([np.full_like(d, np.nan), np.full_like(d, np.nan), d], axis=1)
        origin = np.array([0.0, self.h, 0.0])
        if self.camera is None:
            rc = np.where(np.isnan(rows), np.inf, d)
            return RangeScan(columns=columns, rows=rows, points=pts, range_camera=rc, range_laser=rc.copy())
        return _finish(columns, rows, pts, origin)


# ----------------------------------------------------------------------------------------------------------------
# Evaluation against a rendered scene


def _valid_columns(width: int, taps: int) -> np.ndarray:
    """Columns the spec's border rule leaves detectable: the (taps-1)/2 band at each edge is always dark."""
    b = spec.border_width(taps)
    m = np.zeros(width, dtype=bool)
    m[b : width - b] = True
    return m


def evaluate(scan: RangeScan, truth: object, taps: int = spec.DEFAULT_TAPS, height: int | None = None) -> dict:
    """Compare ``scan`` with a :class:`~plazer.scene.Truth` over the columns with a true surface.

    Excluded, and counted in ``columns_excluded_border``: only what the border rule makes undetectable - the
    ``(taps-1)/2`` columns at each side, and true rows inside the dark band at the top/bottom.
    ``range_rel_err_*`` are ``|r - r_true| / r_true`` (range from the camera) over the true-surface columns
    that returned; ``false_returns`` counts returns in columns without a true surface.
    """
    true_row = np.asarray(truth.row)
    width = len(true_row)
    if len(scan) != width:
        raise ConfigError(f"scan has {len(scan)} columns, truth {width}")
    b = spec.border_width(taps)
    detectable = _valid_columns(width, taps)
    if height is not None:
        detectable &= ~(np.isfinite(true_row) & ((true_row < b - 0.5) | (true_row > height - 1 - b + 0.5)))
    has = np.isfinite(true_row)
    cols = has & detectable
    ret = scan.returned
    both = cols & ret
    rel = np.abs(scan.range_camera[both] - truth.range_camera[both]) / truth.range_camera[both]
    row_err = np.abs(scan.rows[both] - true_row[both])

    def q(a: np.ndarray, p: float) -> float:
        return float(np.percentile(a, p)) if len(a) else float("nan")

    return {
        "columns": int(width),
        "columns_true_surface": int(cols.sum()),
        "columns_excluded_border": int((has & ~detectable).sum()),
        "columns_with_return": int(ret.sum()),
        "columns_returned_true_surface": int(both.sum()),
        "returned_fraction": float(both.sum() / cols.sum()) if cols.sum() else float("nan"),
        "false_returns": int((ret & ~has & detectable).sum()),
        "range_rel_err_median": q(rel, 50),
        "range_rel_err_p95": q(rel, 95),
        "range_rel_err_max": float(rel.max()) if len(rel) else float("nan"),
        "row_err_median_px": q(row_err, 50),
        "row_err_p95_px": q(row_err, 95),
    }


def reflection_bias(scan_all: RangeScan, scan_strongest: RangeScan, truth: object,
                    taps: int = spec.DEFAULT_TAPS, pulled_px: float = 0.25) -> dict:
    """How far a glossy surface's second line pulls the columns it falls in, with and without strongest-segment.

    Over the columns that hold both the true line and a reflection (``truth.reflection_row``), per mode
    (``all`` = every lit pixel counts, ``strongest`` = strongest segment): the median signed row error (pixels;
    negative = pulled up), the median and 95th percentile of the relative range error, and how many columns are
    off by more than ``pulled_px``.  Medians/percentiles rather than means, because a column at a depth edge
    whose blurred neighbour wins (a real effect, but not the reflection's) would otherwise dominate.
    ``reflection_p95_reduction`` is the all-mode p95 divided by the strongest-mode p95.
    """
    refl = np.isfinite(truth.reflection_row) & np.isfinite(truth.row) & _valid_columns(len(truth.row), taps)
    out: dict = {"reflection_columns": int(refl.sum())}
    for name, sc in (("all", scan_all), ("strongest", scan_strongest)):
        m = refl & sc.returned
        err = sc.rows[m] - truth.row[m]
        rel = np.abs(sc.range_camera[m] - truth.range_camera[m]) / truth.range_camera[m]
        out[f"reflection_row_bias_{name}_px"] = float(np.median(err)) if m.any() else float("nan")
        out[f"reflection_range_rel_err_{name}_median"] = float(np.median(rel)) if m.any() else float("nan")
        out[f"reflection_range_rel_err_{name}_p95"] = float(np.percentile(rel, 95)) if m.any() else float("nan")
        out[f"reflection_columns_pulled_{name}"] = int((np.abs(err) > pulled_px).sum())
        out[f"reflection_returned_{name}"] = int(m.sum())
    a, s = out["reflection_range_rel_err_all_p95"], out["reflection_range_rel_err_strongest_p95"]
    out["reflection_p95_reduction"] = float(a / s) if s > 0 else float("nan")
    return out
