"""Camera intrinsics and distortion from chessboard views (OpenCV's calibration, with honest bookkeeping).

The numbers OpenCV's own calibration sample publishes for its ``left*.jpg`` set are reproduced exactly when the
corner refinement uses the sample's settings (an 11 px half-window, 30 iterations or a step below 0.1 px), which
is what ``subpix_window=11, subpix_eps=0.1`` gives.  The defaults differ on purpose: refinement runs to 0.001 px,
and the window is sized from each view's corner spacing (``"auto"``), because an 11 px half-window spans
neighbouring corners when the board is small in the image (``left02.jpg`` is the sample's outlier at 1.18 px for
that reason, and 10-14 px squares get their poses biased by millimetres).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from ..camera import Camera
from ..errors import ConfigError, InputFileError

__all__ = [
    "MIN_VIEWS",
    "BoardView",
    "CameraCalibration",
    "parse_pattern",
    "board_points",
    "read_image",
    "find_board",
    "calibrate_camera",
    "board_pose",
    "overlay",
]

MIN_VIEWS = 3  # fewer views cannot separate focal length, principal point and distortion with any confidence
SAMPLE_SUBPIX_WINDOW = 11
SAMPLE_SUBPIX_EPS = 0.1  # the sample stops refining once a step is below 0.1 px: accurate to ~0.1 px only
SUBPIX_EPS = 0.001
SUBPIX_ITERATIONS = 30
_FIND_FLAGS = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE


def parse_pattern(text: str) -> tuple[int, int]:
    """``"9x6"`` -> (9, 6): inner corners per row and per column of the chessboard."""
    try:
        cols, rows = (int(p) for p in str(text).lower().split("x"))
    except ValueError:
        raise ConfigError(f"pattern must look like COLSxROWS (inner corners, e.g. 9x6), got {text!r}") from None
    if cols < 2 or rows < 2:
        raise ConfigError(f"pattern needs at least 2x2 inner corners, got {cols}x{rows}")
    if cols == rows:
        # A square pattern has a 90 degree ambiguity: the corner order (and so the pose) can flip between views.
        raise ConfigError(f"pattern {cols}x{rows} is square; use a board with different corner counts per side")
    return cols, rows


def board_points(pattern: tuple[int, int], square_m: float) -> np.ndarray:
    """Corner coordinates in the board frame (metres, z = 0), in the order findChessboardCorners returns them."""
    if not (np.isfinite(square_m) and square_m > 0):
        raise ConfigError(f"square size must be > 0, got {square_m}")
    cols, rows = pattern
    obj = np.zeros((rows * cols, 3), np.float32)
    obj[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * square_m
    return obj


def read_image(path: str | Path, flags: int = cv2.IMREAD_COLOR) -> np.ndarray:
    """cv2.imread that raises InputFileError instead of returning None (colour images come back as RGB)."""
    p = Path(path)
    if not p.is_file():
        raise InputFileError(f"{p}: no such file")
    img = cv2.imread(str(p), flags)
    if img is None:
        raise InputFileError(f"{p}: not an image OpenCV can read")
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    return img


def _grey(image: np.ndarray) -> np.ndarray:
    if image.ndim == 2:
        return image
    return cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)


@dataclass
class BoardView:
    """One image's chessboard detection."""

    name: str
    image_size: tuple[int, int]  # (width, height)
    corners: np.ndarray | None  # (N, 2) float32 refined corners, None if the board was not found
    reason: str = ""  # why the view was rejected

    @property
    def found(self) -> bool:
        return self.corners is not None


def _auto_window(corners: np.ndarray, pattern: tuple[int, int]) -> int:
    # Refinement must not reach the neighbouring corner: keep the whole window inside ~0.8 spacing.
    cols, rows = pattern
    grid = corners.reshape(rows, cols, 2)
    d = min(np.linalg.norm(np.diff(grid, axis=1), axis=2).min(), np.linalg.norm(np.diff(grid, axis=0), axis=2).min())
    return int(np.clip(np.floor(0.4 * d), 2, SAMPLE_SUBPIX_WINDOW))


def find_board(image: np.ndarray, pattern: tuple[int, int], name: str = "",
               subpix_window: int | str = "auto", subpix_eps: float = SUBPIX_EPS) -> BoardView:
    """Detect and refine the chessboard corners of one image."""
    g = _grey(np.asarray(image))
    if g.dtype != np.uint8:
        raise InputFileError(f"{name or 'image'}: chessboard images must be 8-bit, got {g.dtype}")
    size = (int(g.shape[1]), int(g.shape[0]))
    # FAST_CHECK rejects most board-less images quickly but also misses small boards (~10 px squares), so a
    # miss is retried without it.
    ok, corners = cv2.findChessboardCorners(g, pattern, flags=_FIND_FLAGS | cv2.CALIB_CB_FAST_CHECK)
    if not ok:
        ok, corners = cv2.findChessboardCorners(g, pattern, flags=_FIND_FLAGS)
    if not ok:
        return BoardView(name, size, None, f"no {pattern[0]}x{pattern[1]} chessboard found")
    win = _auto_window(corners.reshape(-1, 2), pattern) if subpix_window == "auto" else int(subpix_window)
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, SUBPIX_ITERATIONS, float(subpix_eps))
    corners = cv2.cornerSubPix(g, corners, (win, win), (-1, -1), criteria)
    return BoardView(name, size, corners.reshape(-1, 2).astype(np.float32))


@dataclass
class CameraCalibration:
    """Result of :func:`calibrate_camera`: the camera plus everything needed to judge it."""

    camera: Camera
    rms: float  # OpenCV's RMS reprojection error over all corners (px)
    per_view_rms: list[float]
    views_used: list[str]
    views_rejected: dict[str, str]  # name -> reason
    rvecs: list[np.ndarray]
    tvecs: list[np.ndarray]
    pattern: tuple[int, int]
    square_m: float
    flags: int
    corners: list[np.ndarray] = field(repr=False, default_factory=list)

    def board_distance(self, i: int) -> float:
        """Distance from the camera centre to view ``i``'s board origin (metres)."""
        return float(np.linalg.norm(self.tvecs[i]))

    def summary(self) -> dict:
        c = self.camera
        return {
            "fx": c.fx, "fy": c.fy, "cx": c.cx, "cy": c.cy, "dist": list(c.dist),
            "image_size": [c.width, c.height], "rms": self.rms,
            "per_view_rms": dict(zip(self.views_used, self.per_view_rms)),
            "views_used": self.views_used, "views_rejected": self.views_rejected,
            "pattern": f"{self.pattern[0]}x{self.pattern[1]}", "square_mm": self.square_m * 1e3,
        }


def calibrate_camera(
    images: Sequence[np.ndarray | str | Path],
    pattern: tuple[int, int],
    square_m: float,
    *,
    names: Sequence[str] | None = None,
    fix_aspect: bool = False,
    subpix_window: int | str = "auto",
    subpix_eps: float = SUBPIX_EPS,
    min_views: int = MIN_VIEWS,
    progress: Callable | None = None,
) -> CameraCalibration:
    """Chessboard calibration over images (arrays or paths); views without a board are rejected by name.

    ``fix_aspect`` is OpenCV's ``CALIB_FIX_ASPECT_RATIO`` with the ratio 1 (square pixels), as in the OpenCV
    sample's published result.  ``progress`` wraps the image iterable (e.g. tqdm) for long runs.
    """
    if names is None:
        names = [str(im) if isinstance(im, (str, Path)) else f"view{i + 1}" for i, im in enumerate(images)]
    if len(names) != len(images):
        raise ConfigError("one name per image is needed")
    obj = board_points(pattern, square_m)
    views: list[BoardView] = []
    it = zip(images, names)
    for im, name in (progress(it, total=len(names)) if progress else it):
        arr = read_image(im, cv2.IMREAD_GRAYSCALE) if isinstance(im, (str, Path)) else np.asarray(im)
        views.append(find_board(arr, pattern, name, subpix_window, subpix_eps))
    sizes = {v.image_size for v in views}
    if len(sizes) > 1:
        raise InputFileError(f"calibration images differ in size: {sorted(sizes)}; one camera mode per calibration")
    used = [v for v in views if v.found]
    rejected = {v.name: v.reason for v in views if not v.found}
    if len(used) < min_views:
        raise ConfigError(
            f"chessboard found in {len(used)} of {len(views)} images, need at least {min_views}"
            + (f" (rejected: {', '.join(rejected)})" if rejected else "")
        )
    size = views[0].image_size
    flags = cv2.CALIB_FIX_ASPECT_RATIO if fix_aspect else 0
    k0 = np.eye(3)
    rms, k, d, rvecs, tvecs = cv2.calibrateCamera(
        [obj] * len(used), [v.corners.reshape(-1, 1, 2) for v in used], size, k0, None, flags=flags
    )
    per_view = []
    for v, r, t in zip(used, rvecs, tvecs):
        p, _ = cv2.projectPoints(obj, r, t, k, d)
        per_view.append(float(np.sqrt(np.mean(np.sum((p.reshape(-1, 2) - v.corners) ** 2, axis=1)))))
    cam = Camera(width=size[0], height=size[1], fx=float(k[0, 0]), fy=float(k[1, 1]), cx=float(k[0, 2]),
                 cy=float(k[1, 2]), dist=tuple(float(x) for x in d.ravel()[:5]))
    return CameraCalibration(
        camera=cam, rms=float(rms), per_view_rms=per_view, views_used=[v.name for v in used],
        views_rejected=rejected, rvecs=[np.asarray(r).reshape(3) for r in rvecs],
        tvecs=[np.asarray(t).reshape(3) for t in tvecs], pattern=tuple(pattern), square_m=float(square_m),
        flags=flags, corners=[v.corners for v in used],
    )


def board_pose(camera: Camera, view: BoardView, pattern: tuple[int, int], square_m: float
               ) -> tuple[np.ndarray, np.ndarray]:
    """Board pose (rotation matrix R, translation t; X_cam = R X_board + t) by solvePnP with the intrinsics."""
    if not view.found:
        raise ConfigError(f"{view.name}: {view.reason}")
    if view.image_size != (camera.width, camera.height):
        raise ConfigError(f"{view.name}: image is {view.image_size[0]}x{view.image_size[1]}, the calibration is "
                          f"for {camera.width}x{camera.height}")
    obj = board_points(pattern, square_m)
    ok, r, t = cv2.solvePnP(obj, view.corners.reshape(-1, 1, 2), camera.matrix, camera.dist_coeffs,
                            flags=cv2.SOLVEPNP_ITERATIVE)
    if not ok:  # pragma: no cover - solvePnP succeeds on any found board
        raise ConfigError(f"{view.name}: board pose could not be solved")
    return cv2.Rodrigues(r)[0], t.reshape(3)


def overlay(image: np.ndarray, corners: np.ndarray, reprojected: np.ndarray, label: str) -> np.ndarray:
    """Detected corners (green circles), reprojected ones (red crosses) and the error vectors scaled 10x."""
    img = image if image.ndim == 3 else cv2.cvtColor(image, cv2.COLOR_GRAY2RGB)
    img = np.ascontiguousarray(img.copy())
    for c, p in zip(corners.reshape(-1, 2), reprojected.reshape(-1, 2)):
        cc = tuple(int(round(x)) for x in c)
        cv2.circle(img, cc, 4, (0, 200, 0), 1, cv2.LINE_AA)
        tip = tuple(int(round(x)) for x in c + 10.0 * (p - c))
        cv2.line(img, cc, tip, (255, 160, 0), 1, cv2.LINE_AA)
        pp = tuple(int(round(x)) for x in p)
        cv2.drawMarker(img, pp, (255, 0, 0), cv2.MARKER_CROSS, 6, 1)
    cv2.putText(img, label, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (255, 255, 0), 1, cv2.LINE_AA)
    return img


def reprojection_overlays(cal: CameraCalibration, images: Sequence[np.ndarray]) -> list[np.ndarray]:
    """One overlay per used view (``images`` in the order of ``cal.views_used``)."""
    obj = board_points(cal.pattern, cal.square_m)
    out = []
    for img, name, c, r, t, e in zip(images, cal.views_used, cal.corners, cal.rvecs, cal.tvecs, cal.per_view_rms):
        p, _ = cv2.projectPoints(obj, r, t, cal.camera.matrix, cal.camera.dist_coeffs)
        out.append(overlay(img, c, p, f"{Path(name).name}: {e:.3f} px rms (errors x10)"))
    return out
