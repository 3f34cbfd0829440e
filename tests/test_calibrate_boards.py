"""Board detection for the camera calibration: dark pictures, square chessboards, circle grids, ChArUco boards,
repeated views.

Real data: OpenCV's left*.jpg set (tests/data/opencv_left_chessboard) and darkened copies of it written here;
synthetic data: boards rendered by plazer.calibrate.synth with known intrinsics, with clutter beside the target.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from plazer import cli
from plazer.calibrate import calfile, synth
from plazer.calibrate import camera as ccam
from plazer.camera import Camera
from plazer.errors import ConfigError

DATA = Path(__file__).resolve().parent / "data" / "opencv_left_chessboard"
CLASSIC_FLAGS = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
CAMERA = Camera(640, 480, 610.0, 608.0, 322.5, 236.0, (-0.1, 0.03, 0.0005, -0.0003, 0.0))


def _left() -> list[Path]:
    images = sorted(DATA.glob("left*.jpg"))
    assert len(images) == 13, f"test data missing in {DATA}"
    return images


def _classic_finds(grey: np.ndarray, pattern: tuple[int, int]) -> bool:
    """The classic detector as the calibration used it alone: with, then without the fast check."""
    return bool(cv2.findChessboardCorners(grey, pattern, flags=CLASSIC_FLAGS | cv2.CALIB_CB_FAST_CHECK)[0]
                or cv2.findChessboardCorners(grey, pattern, flags=CLASSIC_FLAGS)[0])


def _darken(path: Path, gain: float, noise: float, seed: int) -> np.ndarray:
    """Gamma 3 (a dark picture's tone curve), exposure ``gain``, then sensor noise of ``noise`` grey levels."""
    g = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE).astype(np.float64) / 255.0
    rng = np.random.default_rng(seed)
    return np.clip(np.rint(gain * 255.0 * g ** 3 + rng.normal(0.0, noise, g.shape)), 0, 255).astype(np.uint8)


# ----------------------------------------------------------------------------------------------------------------
# Dark pictures of OpenCV's board


def test_darkened_copy_found_where_the_classic_detector_fails(tmp_path: Path, capsys: pytest.CaptureFixture
                                                              ) -> None:
    # Gamma 3 at a quarter exposure with 2 grey levels of noise: an underexposed indoor picture.
    paths, classic_misses = [], []
    for i, src in enumerate(_left()):
        dark = _darken(src, 0.25, 2.0, seed=i)
        p = tmp_path / f"dark_{src.stem}.png"  # lossless: JPEG would smooth the noise away
        cv2.imwrite(str(p), dark)
        paths.append(p)
        if not _classic_finds(cv2.imread(str(p), cv2.IMREAD_GRAYSCALE), (9, 6)):
            classic_misses.append(str(p))
    assert len(classic_misses) >= 4, classic_misses
    out = tmp_path / "cal.yml"
    rc = cli.main(["calibrate", "camera", *map(str, paths), "--pattern", "9x6", "--square", "25", "--fix-aspect",
                   "--out", str(out), "--json"])
    res = json.loads(capsys.readouterr().out)
    assert rc == 0
    found_missed = [p for p in classic_misses if p in res["views_used"]]
    assert found_missed == classic_misses and not res["views_rejected"]  # measured: 6 missed, all 6 found
    fs = cv2.FileStorage(str(DATA / "left_intrinsics.yml"), cv2.FILE_STORAGE_READ)
    pub = fs.getNode("camera_matrix").mat()
    assert abs(res["fx"] - pub[0, 0]) < 5.0 and abs(res["cx"] - pub[0, 2]) < 2.0 and abs(res["cy"] - pub[1, 2]) < 2.0
    assert calfile.load(out).camera.fx == pytest.approx(res["fx"])


def test_gamma_3_copy_every_board_found(tmp_path: Path) -> None:
    darks = [_darken(p, 1.0, 0.0, seed=0) for p in _left()]
    views = [ccam.find_board(d, (9, 6), f"dark{i}") for i, d in enumerate(darks)]
    assert all(v.found for v in views), [v.name for v in views if not v.found]


# ----------------------------------------------------------------------------------------------------------------
# Repeated views and the view minimum


def test_same_picture_three_times_exits_2(tmp_path: Path, capfd: pytest.CaptureFixture) -> None:
    a = str(_left()[0])
    out = tmp_path / "cal.yml"
    rc = cli.main(["calibrate", "camera", a, a, a, "--pattern", "9x6", "--square", "25", "--out", str(out)])
    err = capfd.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "3 times" in err and not out.exists()


def test_copies_of_one_picture_are_one_view(tmp_path: Path, capfd: pytest.CaptureFixture) -> None:
    src = _left()
    copies = []
    for k in range(3):  # distinct files, one picture: caught by the board positions, not the names
        p = tmp_path / f"copy{k}.jpg"
        p.write_bytes(src[0].read_bytes())
        copies.append(str(p))
    out = tmp_path / "cal.yml"
    rc = cli.main(["calibrate", "camera", *copies, str(src[1]), "--pattern", "9x6", "--square", "25",
                   "--out", str(out)])
    err = capfd.readouterr().err
    assert rc == 2 and "2 distinct" in err and "need at least 3" in err and not out.exists()
    # With enough other views the repeats are rejected by name and the rest calibrates.
    cal = ccam.calibrate_camera([*copies, *src[1:4]], (9, 6), 0.025)
    assert cal.views_used == [copies[0], *map(str, src[1:4])]
    assert all("same board pose as" in cal.views_rejected[c] for c in copies[1:])


def test_near_identical_rendered_views_rejected() -> None:
    rd = synth.TargetRenderer(Camera(320, 240, 300.0, 300.0, 160.0, 120.0), ss=2)
    poses = synth.board_view_poses(rd.camera, 4, (7, 5), 0.02, seed=4, fill=0.5)
    r, t = poses[0]
    # The same pose again, 0.3 mm and 0.1 degree away with other noise: nothing a calibration can use.
    r2 = cv2.Rodrigues(cv2.Rodrigues(r)[0] + 0.0017)[0]
    images = [rd.board(r, t, (7, 5), 0.02, seed=1), rd.board(r2, t + 3e-4, (7, 5), 0.02, seed=2)]
    images += [rd.board(rr, tt, (7, 5), 0.02, seed=3 + k) for k, (rr, tt) in enumerate(poses[1:])]
    cal = ccam.calibrate_camera(images, (7, 5), 0.02)
    assert cal.views_used == ["view1", "view3", "view4", "view5"] and list(cal.views_rejected) == ["view2"]


@pytest.mark.parametrize("n", ["0", "1", "2"])
def test_min_views_below_three_refused(n: str, tmp_path: Path, capfd: pytest.CaptureFixture) -> None:
    rc = cli.main(["calibrate", "camera", str(_left()[0]), "--pattern", "9x6", "--square", "25", "--min-views", n,
                   "--out", str(tmp_path / "c.yml")])
    err = capfd.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "--min-views" in err and "from 3" in err
    with pytest.raises(ConfigError, match="at least 3 views"):
        ccam.calibrate_camera(_left()[:3], (9, 6), 0.025, min_views=int(n))


# ----------------------------------------------------------------------------------------------------------------
# Pattern options


@pytest.mark.parametrize("argv, msg", [
    (["--pattern", "7"], "COLSxROWS"),
    (["--pattern", "1x7"], "at least 2x2"),
    (["--pattern", "7x7", "--marker", "10"], "--marker applies to --pattern-type charuco"),
    (["--pattern", "7x7", "--pattern-type", "charuco", "--marker", "25"], "below the square size"),
    (["--pattern", "7x7", "--pattern-type", "charuco", "--dictionary", "DICT_9X9"], "marker dictionary"),
    (["--pattern", "60x60", "--pattern-type", "charuco", "--dictionary", "4X4_50"], "needs 1800 markers"),
    (["--pattern", "7x7", "--pattern-type", "dots"], "--pattern-type"),
])
def test_pattern_options_refused_with_the_reason(argv: list[str], msg: str, tmp_path: Path,
                                                 capfd: pytest.CaptureFixture) -> None:
    out = tmp_path / "c.yml"
    rc = cli.main(["calibrate", "camera", str(_left()[0]), "--square", "25", *argv, "--out", str(out)])
    err = capfd.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and msg in err and "parse_pattern" not in err and not out.exists()


def test_square_pattern_accepted(tmp_path: Path, capfd: pytest.CaptureFixture) -> None:
    # 7x7 parses; the run then fails for the real reason (no such board in these pictures).
    rc = cli.main(["calibrate", "camera", *map(str, _left()[:3]), "--pattern", "7x7", "--square", "25",
                   "--out", str(tmp_path / "c.yml")])
    err = capfd.readouterr().err
    assert rc == 2 and "chessboard found in 0 of 3 images" in err and "parse_pattern" not in err


def test_canonical_order_undoes_every_grid_symmetry() -> None:
    cols = rows = 5
    rng = np.random.default_rng(0)
    h = np.array([[40.0, 6.0, 100.0], [-5.0, 38.0, 80.0], [1e-3, 2e-4, 1.0]])  # a perspective view of the grid
    g = np.c_[np.mgrid[0:cols, 0:rows].T.reshape(-1, 2), np.ones(cols * rows)] @ h.T
    pts = (g[:, :2] / g[:, 2:]) + rng.normal(0, 0.05, (cols * rows, 2))
    want = ccam.canonical_order(pts, (cols, rows))
    np.testing.assert_array_equal(want, pts)  # this view's detector order already follows the rule
    for perm in ccam._grid_symmetries((cols, rows)):
        np.testing.assert_array_equal(ccam.canonical_order(pts[perm], (cols, rows)), want)


# ----------------------------------------------------------------------------------------------------------------
# Rendered rigs: known intrinsics, clutter beside the target


def _render(board: ccam.Board, n: int, seed: int, clutter: int = 15) -> list[np.ndarray]:
    """``n`` views of ``board`` by the calibration guides' plan, dots and bars strewn beside the target."""
    span = board.object_points()[:, :2].max(axis=0) / board.square_m
    proxy = (int(round(span[0])) + 1, int(round(span[1])) + 1)  # the chessboard of the same extent
    rd = synth.TargetRenderer(CAMERA, ss=3)
    poses = synth.board_view_poses(CAMERA, n, proxy, board.square_m, seed=seed, fill=0.4, extra_fill=0.5)
    rng = np.random.default_rng(seed)
    return [synth.add_clutter(rd.board(r, t, board, seed=seed * 100 + i),
                              synth.board_outline_px(CAMERA, r, t, board), rng, n=clutter, size_px=6)
            for i, (r, t) in enumerate(poses)]


def _check_intrinsics(res: dict, tol_px: float) -> None:
    for key in ("fx", "fy", "cx", "cy"):
        assert abs(res[key] - getattr(CAMERA, key)) < tol_px, (key, res[key], getattr(CAMERA, key))


def test_circle_grid_rig_7x7(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    board = ccam.Board("circles", (7, 7), 0.02)
    paths = []
    for i, img in enumerate(_render(board, 13, seed=3)):
        paths.append(tmp_path / f"grid{i:02d}.png")
        cv2.imwrite(str(paths[-1]), img)
    rc = cli.main(["calibrate", "camera", *map(str, paths), "--pattern-type", "circles", "--pattern", "7x7",
                   "--square", "20", "--out", str(tmp_path / "cal.yml"), "--json"])
    res = json.loads(capsys.readouterr().out)
    assert rc == 0 and len(res["views_used"]) == 13 and res["pattern_type"] == "circles"
    _check_intrinsics(res, 0.5)  # measured: fx -0.18, fy -0.18, cx -0.14, cy -0.00 px
    assert res["rms"] < 0.05
    assert calfile.load(tmp_path / "cal.yml").provenance["camera"]["pattern_type"] == "circles"


def test_square_chessboard_rig_7x7() -> None:
    board = ccam.Board("chessboard", (7, 7), 0.02)
    images = _render(board, 13, seed=3)
    cal = ccam.calibrate_camera(images, board)
    assert len(cal.views_used) == 13
    _check_intrinsics(cal.summary(), 0.5)  # measured: fx -0.15, fy -0.19, cx 0.30, cy 0.00 px
    # Each view numbered by the rule: the first corner is the grid's top-left one in the image, rows run right.
    for c in cal.corners:
        g = c.reshape(7, 7, 2)
        assert np.argmin(c.sum(axis=1)) == 0 and (g[:, -1, 0] > g[:, 0, 0]).all() and (g[-1, :, 1] > g[0, :, 1]).all()


@pytest.mark.slow
def test_asymmetric_circle_grid_rig() -> None:
    board = ccam.Board("acircles", (11, 4), 0.015)
    cal = ccam.calibrate_camera(_render(board, 20, seed=3), board)
    assert len(cal.views_used) >= 18  # measured 19: one tall tilted pose leaves the frame
    _check_intrinsics(cal.summary(), 1.0)  # measured: fx -0.14, fy -0.22, cx -0.72, cy -0.10 px


@pytest.mark.slow
def test_charuco_rig() -> None:
    # ChArUco corners come out at ~0.1 px RMS in these renders (chessboard corners ~0.05 px): looser bounds.
    board = ccam.Board("charuco", (8, 6), 0.025)
    cal = ccam.calibrate_camera(_render(board, 20, seed=3), board)
    assert len(cal.views_used) == 20 and set(cal.detectors) == {"charuco"} and cal.rms < 0.15
    _check_intrinsics(cal.summary(), 2.0)  # measured: fx 0.17, fy -0.16, cx -1.47, cy -0.29 px
