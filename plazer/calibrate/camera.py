"""Camera intrinsics and distortion from calibration-board views (OpenCV's calibration, with honest bookkeeping).

Boards: chessboards (``findChessboardCornersSB`` first, then the classic detector, then the classic detector on
a lightly blurred, contrast-equalised (CLAHE) copy, which finds boards in dark or unevenly lit pictures), symmetric and
asymmetric circle grids (``findCirclesGrid``) and ChArUco boards (``cv2.aruco``).

The numbers OpenCV's own calibration sample publishes for its ``left*.jpg`` set are reproduced when the
corner refinement uses the sample's settings (an 11 px half-window, 30 iterations or a step below 0.1 px), which
is what ``subpix_window=11, subpix_eps=0.1`` gives.  The defaults differ on purpose: refinement runs to 0.001 px,
and the window is sized from each view's corner spacing (``"auto"``), because an 11 px half-window spans
neighbouring corners when the board is small in the image (``left02.jpg`` is the sample's outlier at 1.18 px for
that reason, and 10-14 px squares get their poses biased by millimetres).

A grid of identical points (a chessboard's corners, a symmetric circle grid) looks the same after a half turn,
and a square one after a quarter turn, so detectors number its points from any of those starting corners.
Every such view is renumbered by one fixed rule (:func:`canonical_order`), so that the board frame, and with it
the pose a laser calibration places the target by, is the same physical corner in every view.  Any numbering
is a rigid motion of the grid, so the intrinsics do not depend on the rule; the board origin does, and the rule
cannot tell a square board's quarter turns apart when the board is rolled near 45 degrees in the image: where
the origin must be one physical corner in every view, an asymmetric grid or a ChArUco board names it.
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
    "PATTERN_TYPES",
    "Board",
    "BoardView",
    "CameraCalibration",
    "parse_pattern",
    "board_points",
    "canonical_order",
    "read_image",
    "find_board",
    "calibrate_camera",
    "board_pose",
    "overlay",
]

MIN_VIEWS = 3  # fewer views cannot separate focal length, principal point and distortion with any confidence
PATTERN_TYPES = ("chessboard", "circles", "acircles", "charuco")
SAMPLE_SUBPIX_WINDOW = 11
SAMPLE_SUBPIX_EPS = 0.1  # the sample stops refining once a step is below 0.1 px: accurate to ~0.1 px only
SUBPIX_EPS = 0.001
SUBPIX_ITERATIONS = 30
DUPLICATE_FRACTION = 0.01  # views whose points all moved less than 1 % of the image diagonal add no constraint
CHARUCO_MIN_CORNERS = 6  # a homography needs 4; 6 leaves a check on each of them
DEFAULT_DICTIONARY = "DICT_6X6_250"  # OpenCV's tutorial boards
DEFAULT_MARKER_FRACTION = 0.75  # marker side over square side of the common printed ChArUco boards
_FIND_FLAGS = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
_SB_FLAGS = cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY


def parse_pattern(text: str) -> tuple[int, int]:
    """``"9x6"`` -> (9, 6): points per row and rows of the board (a chessboard's inner corners, a grid's circles,
    a ChArUco board's squares).  Square patterns are allowed: their orderings are made consistent per view."""
    try:
        cols, rows = (int(p) for p in str(text).lower().split("x"))
    except ValueError:
        raise ConfigError(f"pattern must look like COLSxROWS (e.g. 9x6), got {text!r}") from None
    if cols < 2 or rows < 2:
        raise ConfigError(f"pattern needs at least 2x2 points, got {cols}x{rows}")
    if cols * rows > 100_000:
        raise ConfigError(f"pattern {cols}x{rows} has more points than any printable board")
    return cols, rows


def aruco_dictionaries() -> list[str]:
    """Names of OpenCV's predefined marker dictionaries (``DICT_4X4_50`` ...)."""
    return sorted(n for n in dir(cv2.aruco) if n.startswith("DICT_"))


@dataclass(frozen=True)
class Board:
    """A calibration target: its kind, its pattern and its spacing.

    ``pattern`` is (points per row, rows) for chessboards (inner corners) and circle grids, and (squares per row,
    rows) for ChArUco boards.  ``square_m`` is the square side of a chessboard or ChArUco board, the centre
    spacing of a symmetric circle grid, and, as in OpenCV's calibration sample, half the centre spacing along a
    row of an asymmetric grid (which is also the spacing between rows).
    """

    kind: str
    pattern: tuple[int, int]
    square_m: float
    marker_m: float | None = None  # ChArUco: marker side; default DEFAULT_MARKER_FRACTION of the square
    dictionary: str = DEFAULT_DICTIONARY

    def __post_init__(self) -> None:
        if self.kind not in PATTERN_TYPES:
            raise ConfigError(f"board type must be one of {', '.join(PATTERN_TYPES)}, got {self.kind!r}")
        cols, rows = self.pattern
        if min(cols, rows) < 2:
            raise ConfigError(f"pattern needs at least 2x2 points, got {cols}x{rows}")
        if self.kind == "charuco" and min(cols, rows) < 3:
            raise ConfigError(f"a ChArUco board needs at least 3x3 squares, got {cols}x{rows}")
        if not (np.isfinite(self.square_m) and self.square_m > 0):
            raise ConfigError(f"square size must be > 0, got {self.square_m}")
        if self.kind == "charuco":
            if self.dictionary not in aruco_dictionaries():
                raise ConfigError(f"unknown marker dictionary {self.dictionary!r} (e.g. {DEFAULT_DICTIONARY})")
            m = self.marker
            if not (np.isfinite(m) and 0 < m < self.square_m):
                raise ConfigError(f"marker size must be above 0 and below the square size "
                                  f"({self.square_m * 1e3:g} mm), got {m * 1e3:g} mm")
            n = (cols * rows) // 2
            have = self._dictionary().bytesList.shape[0]
            if n > have:
                raise ConfigError(f"a {cols}x{rows} ChArUco board needs {n} markers, {self.dictionary} has {have}")

    @property
    def marker(self) -> float:
        return self.marker_m if self.marker_m is not None else DEFAULT_MARKER_FRACTION * self.square_m

    @property
    def label(self) -> str:
        return f"{self.pattern[0]}x{self.pattern[1]} {self.kind}"

    @property
    def symmetric(self) -> bool:
        """Its points look the same after a half turn (quarter turn if square): the numbering is ambiguous."""
        return self.kind in ("chessboard", "circles")

    def _dictionary(self) -> cv2.aruco.Dictionary:
        return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))

    def charuco(self) -> cv2.aruco.CharucoBoard:
        return cv2.aruco.CharucoBoard(self.pattern, self.square_m, self.marker, self._dictionary())

    def object_points(self) -> np.ndarray:
        """All points in the board frame (metres, z = 0), in the detector's order; for ChArUco indexed by id."""
        cols, rows = self.pattern
        s = self.square_m
        if self.kind == "charuco":
            return np.asarray(self.charuco().getChessboardCorners(), np.float32).reshape(-1, 3)
        obj = np.zeros((rows * cols, 3), np.float32)
        if self.kind == "acircles":
            j, i = np.mgrid[0:rows, 0:cols]
            obj[:, 0] = ((2 * i + j % 2) * s).ravel()
            obj[:, 1] = (j * s).ravel()
        else:
            obj[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * s
        return obj

    def outline(self) -> np.ndarray:
        """The (x, y) corners of the printed area in the board frame (metres): the points' extent plus a margin."""
        p = self.object_points()[:, :2]
        lo, hi = p.min(axis=0), p.max(axis=0)
        m = {"chessboard": self.square_m, "charuco": 0.0}.get(self.kind, self.square_m * 0.5)
        lo, hi = lo - m, hi + m
        return np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])


def as_board(pattern: tuple[int, int] | Board, square_m: float | None = None) -> Board:
    """A Board from a chessboard pattern and square size (the older call form), or the Board itself."""
    if isinstance(pattern, Board):
        return pattern
    if square_m is None:
        raise ConfigError("a square size is needed")
    return Board("chessboard", tuple(pattern), float(square_m))


def board_points(pattern: tuple[int, int] | Board, square_m: float | None = None) -> np.ndarray:
    """Point coordinates in the board frame (metres, z = 0), in the order the detectors return them."""
    return as_board(pattern, square_m).object_points()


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
    """One image's board detection."""

    name: str
    image_size: tuple[int, int]  # (width, height)
    corners: np.ndarray | None  # (N, 2) float32 image points, None if the board was not found
    reason: str = ""  # why the view was rejected
    object_points: np.ndarray | None = field(default=None, repr=False)  # (N, 3) board-frame points of ``corners``
    ids: np.ndarray | None = field(default=None, repr=False)  # index of each point in the board's full point list
    detector: str = ""  # which detector found the board

    @property
    def found(self) -> bool:
        return self.corners is not None


def _grid_symmetries(pattern: tuple[int, int]) -> list[np.ndarray]:
    """Index permutations of a cols x rows grid that map it onto itself: flips, and transposes if square."""
    cols, rows = pattern
    idx = np.arange(cols * rows).reshape(rows, cols)
    cands = [idx, idx[:, ::-1], idx[::-1, :], idx[::-1, ::-1]]
    if cols == rows:
        cands += [c.T for c in cands]
    return [c.ravel() for c in cands]


def canonical_order(points: np.ndarray, pattern: tuple[int, int]) -> np.ndarray:
    """The grid's points renumbered by a fixed rule: of the numberings the grid's symmetry allows, the one whose
    rows run most nearly left to right and whose columns run most nearly top to bottom in the image, with the
    board seen from its front (rows turn clockwise into columns, as the image axes do)."""
    cols, rows = pattern
    pts = np.asarray(points, np.float64).reshape(-1, 2)
    best, best_score = None, -np.inf
    for perm in _grid_symmetries(pattern):
        g = pts[perm].reshape(rows, cols, 2)
        ex = (g[:, -1] - g[:, 0]).mean(axis=0)
        ey = (g[-1] - g[0]).mean(axis=0)
        ex /= np.linalg.norm(ex) + 1e-12
        ey /= np.linalg.norm(ey) + 1e-12
        front = ex[0] * ey[1] - ex[1] * ey[0] > 0
        score = ex[0] + ey[1] + (10.0 if front else 0.0)
        if score > best_score + 1e-9:
            best, best_score = perm, score
    return np.asarray(points).reshape(-1, 2)[best]


def _auto_window(corners: np.ndarray, pattern: tuple[int, int]) -> int:
    # Refinement must not reach the neighbouring corner: keep the whole window inside ~0.8 spacing.
    cols, rows = pattern
    grid = corners.reshape(rows, cols, 2)
    d = min(np.linalg.norm(np.diff(grid, axis=1), axis=2).min(), np.linalg.norm(np.diff(grid, axis=0), axis=2).min())
    return int(np.clip(np.floor(0.4 * d), 2, SAMPLE_SUBPIX_WINDOW))


def _charuco_window(corners: np.ndarray, board: Board) -> int:
    """The refinement half-window for ChArUco corners: inside the white margin a marker leaves around each corner
    (half the square minus half the marker, scaled by the nearest-neighbour spacing in the image), since the
    marker's own edges would pull a larger window off the corner."""
    p = corners.reshape(-1, 2).astype(np.float64)
    d = np.linalg.norm(p[:, None] - p[None], axis=2)
    np.fill_diagonal(d, np.inf)
    margin = d.min() * (board.square_m - board.marker) / (2 * board.square_m)
    return int(np.clip(np.floor(0.7 * margin), 2, SAMPLE_SUBPIX_WINDOW))


def _clahe(g: np.ndarray) -> np.ndarray:
    """Contrast equalised tile by tile, after a light blur: in a dark picture the equalisation would otherwise
    raise the sensor noise with the board until the quad finder sees noise."""
    return cv2.createCLAHE(clipLimit=3.0, tileGridSize=(8, 8)).apply(cv2.GaussianBlur(g, (0, 0), 1.0))


def _find_chessboard(g: np.ndarray, pattern: tuple[int, int]) -> tuple[np.ndarray | None, str]:
    ok, c = cv2.findChessboardCornersSB(g, pattern, flags=_SB_FLAGS)
    if ok:
        return c, "sb"
    # FAST_CHECK rejects most board-less images quickly but also misses small boards (~10 px squares), so a
    # miss is retried without it.
    for img, name in ((g, "classic"), (_clahe(g), "classic+clahe")):
        ok, c = cv2.findChessboardCorners(img, pattern, flags=_FIND_FLAGS | cv2.CALIB_CB_FAST_CHECK)
        if not ok:
            ok, c = cv2.findChessboardCorners(img, pattern, flags=_FIND_FLAGS)
        if ok:
            return c, name
    return None, ""


def _find_circles(g: np.ndarray, board: Board) -> tuple[np.ndarray | None, str]:
    grid = cv2.CALIB_CB_ASYMMETRIC_GRID if board.kind == "acircles" else cv2.CALIB_CB_SYMMETRIC_GRID
    # Dark dots on white first; light dots on black by inverting; clustering copes with perspective and clutter.
    for img, name in ((g, "circles"), (255 - g, "circles(inverted)"), (_clahe(g), "circles+clahe")):
        for extra, suffix in ((0, ""), (cv2.CALIB_CB_CLUSTERING, "+clustering")):
            ok, c = cv2.findCirclesGrid(img, board.pattern, flags=grid | extra)
            if ok:
                return c, name + suffix
    return None, ""


def find_board(image: np.ndarray, pattern: tuple[int, int] | Board, name: str = "",
               subpix_window: int | str = "auto", subpix_eps: float = SUBPIX_EPS) -> BoardView:
    """Detect (and for chessboards refine) the board's points in one image.

    ``pattern`` is a :class:`Board`, or a chessboard's (cols, rows) inner corners (the board frame is then in
    squares of 1 m: only the image points and their order matter here)."""
    board = as_board(pattern, 1.0)
    g = _grey(np.asarray(image))
    if g.dtype != np.uint8:
        raise InputFileError(f"{name or 'image'}: board images must be 8-bit, got {g.dtype}")
    size = (int(g.shape[1]), int(g.shape[0]))
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, SUBPIX_ITERATIONS, float(subpix_eps))
    obj_all = board.object_points()
    if board.kind == "charuco":
        corners, ids, _, _ = cv2.aruco.CharucoDetector(board.charuco()).detectBoard(g)
        n = 0 if ids is None else len(ids)
        if n < CHARUCO_MIN_CORNERS:
            return BoardView(name, size, None, f"{n} ChArUco corners of a {board.label} board found, "
                                               f"need at least {CHARUCO_MIN_CORNERS}")
        ids = np.asarray(ids).ravel()
        win = _charuco_window(corners, board) if subpix_window == "auto" else int(subpix_window)
        corners = cv2.cornerSubPix(g, np.ascontiguousarray(corners, np.float32), (win, win), (-1, -1), criteria)
        order = np.argsort(ids)
        return BoardView(name, size, corners.reshape(-1, 2)[order].astype(np.float32), "",
                         obj_all[ids[order]], ids[order], "charuco")
    if board.kind == "chessboard":
        corners, how = _find_chessboard(g, board.pattern)
    else:
        corners, how = _find_circles(g, board)
    if corners is None:
        return BoardView(name, size, None, f"no {board.label} found")
    if board.kind == "chessboard":
        win = _auto_window(corners.reshape(-1, 2), board.pattern) if subpix_window == "auto" else int(subpix_window)
        corners = cv2.cornerSubPix(g, np.ascontiguousarray(corners, np.float32), (win, win), (-1, -1), criteria)
    pts = corners.reshape(-1, 2).astype(np.float32)
    if board.symmetric:
        pts = canonical_order(pts, board.pattern)
    return BoardView(name, size, pts, "", obj_all, np.arange(len(obj_all)), how)


def _duplicate_of(view: BoardView, kept: Sequence[BoardView], limit_px: float) -> BoardView | None:
    """The kept view this one repeats: every common point within ``limit_px`` (and most points in common)."""
    for k in kept:
        common, a, b = np.intersect1d(view.ids, k.ids, return_indices=True)
        if len(common) < 0.75 * max(len(view.ids), len(k.ids)):
            continue
        if np.max(np.linalg.norm(view.corners[a] - k.corners[b], axis=1)) < limit_px:
            return k
    return None


@dataclass
class CameraCalibration:
    """Result of :func:`calibrate_camera`: the camera plus everything needed to judge it."""

    camera: Camera
    rms: float  # OpenCV's RMS reprojection error over all points (px)
    per_view_rms: list[float]
    views_used: list[str]
    views_rejected: dict[str, str]  # name -> reason
    rvecs: list[np.ndarray]
    tvecs: list[np.ndarray]
    pattern: tuple[int, int]
    square_m: float
    flags: int
    corners: list[np.ndarray] = field(repr=False, default_factory=list)
    board: Board | None = None
    object_points: list[np.ndarray] = field(repr=False, default_factory=list)  # per used view
    detectors: list[str] = field(default_factory=list)  # per used view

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
            "pattern_type": self.board.kind if self.board else "chessboard",
            "detector": dict(zip(self.views_used, self.detectors)),
        }


def calibrate_camera(
    images: Sequence[np.ndarray | str | Path],
    pattern: tuple[int, int] | Board,
    square_m: float | None = None,
    *,
    names: Sequence[str] | None = None,
    fix_aspect: bool = False,
    subpix_window: int | str = "auto",
    subpix_eps: float = SUBPIX_EPS,
    min_views: int = MIN_VIEWS,
    duplicate_fraction: float = DUPLICATE_FRACTION,
    progress: Callable | None = None,
) -> CameraCalibration:
    """Board calibration over images (arrays or paths); views without a board are rejected by name.

    ``pattern`` is a :class:`Board`, or a chessboard's inner corners with ``square_m``.  A view whose every
    point lies within ``duplicate_fraction`` of the image diagonal of an earlier view's is rejected as a repeat:
    it adds no constraint but weighs that pose twice, and repeats of one picture would otherwise pass the view
    minimum with intrinsics the data cannot determine.  At least :data:`MIN_VIEWS` distinct views are needed
    whatever ``min_views`` says.  ``fix_aspect`` is OpenCV's ``CALIB_FIX_ASPECT_RATIO`` with the ratio 1
    (square pixels), as in the OpenCV sample's published result.  ``progress`` wraps the image iterable (e.g.
    tqdm) for long runs.
    """
    board = as_board(pattern, square_m)
    if int(min_views) < MIN_VIEWS:
        raise ConfigError(f"at least {MIN_VIEWS} views are needed to calibrate a camera, min_views={min_views}")
    if names is None:
        names = [str(im) if isinstance(im, (str, Path)) else f"view{i + 1}" for i, im in enumerate(images)]
    if len(names) != len(images):
        raise ConfigError("one name per image is needed")
    views: list[BoardView] = []
    it = zip(images, names)
    for im, name in (progress(it, total=len(names)) if progress else it):
        arr = read_image(im, cv2.IMREAD_GRAYSCALE) if isinstance(im, (str, Path)) else np.asarray(im)
        views.append(find_board(arr, board, name, subpix_window, subpix_eps))
    sizes = {v.image_size for v in views}
    if len(sizes) > 1:
        raise InputFileError(f"calibration images differ in size: {sorted(sizes)}; one camera mode per calibration")
    size = views[0].image_size
    limit = float(duplicate_fraction) * float(np.hypot(*size))
    used: list[BoardView] = []
    rejected: dict[str, str] = {}
    for v in views:
        if not v.found:
            rejected[v.name] = v.reason
            continue
        twin = _duplicate_of(v, used, limit)
        if twin is not None:
            rejected[v.name] = (f"same board pose as {twin.name} (no point moved {limit:.1f} px); "
                                "a repeated view adds no constraint")
            continue
        used.append(v)
    need = max(MIN_VIEWS, int(min_views))
    if len(used) < need:
        found = sum(v.found for v in views)
        distinct = f" ({len(used)} distinct)" if found != len(used) else ""
        raise ConfigError(
            f"{board.kind} found in {found} of {len(views)} images{distinct}, need at least {need}"
            + (f" (rejected: {', '.join(rejected)})" if rejected else "")
        )
    flags = cv2.CALIB_FIX_ASPECT_RATIO if fix_aspect else 0
    k0 = np.eye(3)
    objs = [np.ascontiguousarray(v.object_points, np.float32) for v in used]
    rms, k, d, rvecs, tvecs = cv2.calibrateCamera(
        objs, [v.corners.reshape(-1, 1, 2) for v in used], size, k0, None, flags=flags
    )
    per_view = []
    for v, o, r, t in zip(used, objs, rvecs, tvecs):
        p, _ = cv2.projectPoints(o, r, t, k, d)
        per_view.append(float(np.sqrt(np.mean(np.sum((p.reshape(-1, 2) - v.corners) ** 2, axis=1)))))
    cam = Camera(width=size[0], height=size[1], fx=float(k[0, 0]), fy=float(k[1, 1]), cx=float(k[0, 2]),
                 cy=float(k[1, 2]), dist=tuple(float(x) for x in d.ravel()[:5]))
    return CameraCalibration(
        camera=cam, rms=float(rms), per_view_rms=per_view, views_used=[v.name for v in used],
        views_rejected=rejected, rvecs=[np.asarray(r).reshape(3) for r in rvecs],
        tvecs=[np.asarray(t).reshape(3) for t in tvecs], pattern=tuple(board.pattern), square_m=board.square_m,
        flags=flags, corners=[v.corners for v in used], board=board, object_points=objs,
        detectors=[v.detector for v in used],
    )


def board_pose(camera: Camera, view: BoardView, pattern: tuple[int, int] | Board, square_m: float | None = None
               ) -> tuple[np.ndarray, np.ndarray]:
    """Board pose (rotation matrix R, translation t; X_cam = R X_board + t) by solvePnP with the intrinsics."""
    if not view.found:
        raise ConfigError(f"{view.name}: {view.reason}")
    if view.image_size != (camera.width, camera.height):
        raise ConfigError(f"{view.name}: image is {view.image_size[0]}x{view.image_size[1]}, the calibration is "
                          f"for {camera.width}x{camera.height}")
    obj = as_board(pattern, square_m).object_points()
    if view.ids is not None:
        obj = obj[view.ids]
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
    objs = cal.object_points or [board_points(cal.pattern, cal.square_m)] * len(cal.views_used)
    out = []
    for img, name, c, obj, r, t, e in zip(images, cal.views_used, cal.corners, objs, cal.rvecs, cal.tvecs,
                                          cal.per_view_rms):
        p, _ = cv2.projectPoints(obj, r, t, cal.camera.matrix, cal.camera.dist_coeffs)
        out.append(overlay(img, c, p, f"{Path(name).name}: {e:.3f} px rms (errors x10)"))
    return out
