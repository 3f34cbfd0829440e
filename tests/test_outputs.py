"""Writers (CSV, JSON, PLY) read back, and the pictures' shapes and content."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from plazer import outputs, pictures, ranging
from plazer.camera import DEMO_CAMERA, DEMO_LASER
from plazer.errors import FrameError, InputFileError


@pytest.fixture
def scan() -> ranging.RangeScan:
    rows = np.full(640, np.nan)
    rows[10:20] = 300.0
    rows[30] = 200.0  # above the horizon: invalid (NaN range)
    return ranging.Triangulator(DEMO_CAMERA, DEMO_LASER).scan(rows)


def test_csv_round_trip(tmp_path: Path, scan: ranging.RangeScan) -> None:
    outputs.write_csv(tmp_path / "r.csv", scan, extra={"truth": np.arange(640.0)})
    with open(tmp_path / "r.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 640 and list(rows[0]) == [*outputs.CSV_FIELDS, "truth"]
    assert rows[10]["column"] == "10" and float(rows[10]["row_px"]) == 300.0
    assert float(rows[10]["range_camera_m"]) == scan.range_camera[10]  # repr() keeps every bit
    assert float(rows[0]["range_camera_m"]) == math.inf and math.isnan(float(rows[0]["z_m"]))
    assert math.isnan(float(rows[30]["range_camera_m"]))
    assert float(rows[5]["truth"]) == 5.0


def test_json_has_no_nan_and_statuses(tmp_path: Path, scan: ranging.RangeScan) -> None:
    outputs.write_json(tmp_path / "r.json", scan, meta={"summary": {"x": 1}})
    text = (tmp_path / "r.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    obj = json.loads(text)
    s = obj["scan"]
    assert obj["summary"] == {"x": 1}
    assert s["status"][10] == "ok" and s["status"][0] == "no_return" and s["status"][30] == "invalid"
    assert s["range_camera_m"][0] is None and s["range_camera_m"][10] == pytest.approx(scan.range_camera[10])
    assert s["points_m"][10] == pytest.approx(list(scan.points[10]))
    assert s["points_m"][0] is None


def test_ply_binary_round_trip(tmp_path: Path, scan: ranging.RangeScan) -> None:
    n = outputs.write_ply(tmp_path / "p.ply", scan)
    assert n == 10
    data = (tmp_path / "p.ply").read_bytes()
    assert data.startswith(b"ply\nformat binary_little_endian 1.0\n") and b"element vertex 10\n" in data
    v = outputs.read_ply(tmp_path / "p.ply")
    assert len(v) == 10
    np.testing.assert_allclose(np.stack([v["x"], v["y"], v["z"]], axis=1), scan.points[10:20], rtol=1e-6)
    np.testing.assert_array_equal(v["column"], np.arange(10, 20))
    (tmp_path / "bad.ply").write_bytes(data[:-3])
    with pytest.raises(InputFileError):
        outputs.read_ply(tmp_path / "bad.ply")


def test_unwritable_path_is_input_file_error(tmp_path: Path, scan: ranging.RangeScan) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(InputFileError):
        outputs.write_csv(blocker / "sub" / "r.csv", scan)
    with pytest.raises(InputFileError):
        pictures.save_png(blocker / "o.png", np.zeros((4, 4, 3), np.uint8))


def test_overlay_draws_detected_and_truth(scan: ranging.RangeScan) -> None:
    frame = np.zeros((480, 640, 3), np.uint8)
    truth = np.full(640, np.nan)
    truth[400:410] = 100.0
    img = pictures.overlay(frame, scan.rows, truth, taps=7, scale=2)
    assert img.shape == (960, 1280, 3)
    # Green where the detected row (300) is drawn in columns 10..19, cyan at row 100 in 400..409, the border
    # band is hatched, and the middle of the frame stays dark.
    assert img[601, 31, 1] > 150 and img[601, 31, 0] < 100
    assert img[201, 811, 2] > 150 and img[201, 811, 0] < 50
    assert img[2, 600].max() > 50 and img[480, 640].max() == 0
    with pytest.raises(FrameError):
        pictures.overlay(frame[..., 0], scan.rows)
    with pytest.raises(FrameError):
        pictures.overlay(frame, scan.rows[:100])


def test_scan_plot_puts_points_where_they_are(scan: ranging.RangeScan) -> None:
    img = pictures.scan_plot(scan, truth_points=scan.points, size=400, max_range=2.0, hfov_deg=56)
    assert img.shape == (400, 400, 3)
    # The points are at z ~0.99 m, x ~ -0.5 m: pixels (200 + x * ppm, 370 - z * ppm), ppm = 340 / 2.
    ppm = (400 - 60) / 2.0
    p = scan.points[15]
    u, v = int(round(200 + p[0] * ppm)), int(round(370 - p[2] * ppm))
    patch = img[v - 2: v + 3, u - 2: u + 3]
    assert (patch[..., 1] > 150).any()


# ----------------------------------------------------------------------------------------------------------------
# Output folders: the old set whole or the new set whole, never a mix


def _snapshot(d: Path) -> dict[str, bytes]:
    return {str(p.relative_to(d)): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()}


def _write_set(d: Path, tag: str, names: tuple[str, ...] = ("columns.csv", "rows.csv")) -> None:
    out = outputs.OutputSet(d, "--out", names)
    with out:
        for n in names:
            out.path(n).write_text(f"{tag} {n}\n")
        out.commit()


def test_output_set_replaces_the_whole_set(tmp_path: Path) -> None:
    d = tmp_path / "D"
    _write_set(d, "one", ("columns.csv", "rows.csv", "ranges.csv"))
    (d / "mine.txt").write_text("the user's\n")
    (d / "sub").mkdir()
    (d / "sub" / "x").write_text("also the user's\n")
    _write_set(d, "two")
    snap = _snapshot(d)
    # ranges.csv belonged to the previous set: it goes with it, so no old file sits beside the new ones.
    assert snap == {"columns.csv": b"two columns.csv\n", "rows.csv": b"two rows.csv\n",
                    "mine.txt": b"the user's\n", "sub/x": b"also the user's\n",
                    outputs.MANIFEST: b"columns.csv\nrows.csv\n"}
    assert [p.name for p in tmp_path.iterdir()] == ["D"]  # no staging folder left behind


def test_output_set_failure_leaves_the_old_set(tmp_path: Path) -> None:
    d = tmp_path / "D"
    _write_set(d, "one")
    before = _snapshot(d)
    out = outputs.OutputSet(d, "--out", ("columns.csv",))
    with pytest.raises(KeyboardInterrupt), out:
        out.path("columns.csv").write_text("half")
        raise KeyboardInterrupt
    assert _snapshot(d) == before
    assert [p.name for p in tmp_path.iterdir()] == ["D"]


def test_output_set_refuses_bad_targets(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "f").write_text("x")
    with pytest.raises(InputFileError, match="not a folder"):
        outputs.OutputSet(tmp_path / "f")
    with pytest.raises(InputFileError, match="not a folder"):
        outputs.OutputSet(tmp_path / "f" / "sub")
    (tmp_path / "D" / "overlay.png").mkdir(parents=True)
    with pytest.raises(InputFileError, match="overlay.png is a folder"):
        outputs.OutputSet(tmp_path / "D", names=("overlay.png",))
    monkeypatch.chdir(tmp_path / "D")
    with pytest.raises(InputFileError, match="current folder"):
        outputs.OutputSet(".")
    with pytest.raises(InputFileError, match="current folder"):
        outputs.OutputSet(tmp_path)


def test_stale_staging_folders_are_swept(tmp_path: Path) -> None:
    dead = tmp_path / ".D.plazer-999999999-0badf00d"  # no such process
    dead.mkdir()
    (dead / "columns.csv").write_text("left by a killed run")
    _write_set(tmp_path / "D", "one")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["D"]


_WRITER = """
import sys, time
from plazer import outputs
d, tag = sys.argv[1], sys.argv[2]
for i in range(15):
    out = outputs.OutputSet(d, "--out", ("a.txt", "b.txt", "c.txt"))
    with out:
        for n in ("a.txt", "b.txt", "c.txt"):
            out.path(n).write_text(f"{tag}-{i}\\n" * 2000)
        out.commit()
"""


def test_concurrent_runs_never_mix(tmp_path: Path) -> None:
    import subprocess
    import sys

    d = tmp_path / "D"
    _write_set(d, "seed", ("a.txt", "b.txt", "c.txt"))
    procs = [subprocess.Popen([sys.executable, "-c", _WRITER, str(d), f"w{k}"]) for k in range(3)]
    seen = 0
    while any(p.poll() is None for p in procs):
        try:
            texts = {(d / n).read_text() for n in ("a.txt", "b.txt", "c.txt")}
        except FileNotFoundError:  # read across a swap: the folder moved under us, which is no mix
            continue
        # each file is read once, so a swap between two reads can show two sets; a file is never partial
        assert all(len(set(t.splitlines())) == 1 for t in texts)
        seen += 1
    assert all(p.wait() == 0 for p in procs)
    final = {(d / n).read_text() for n in ("a.txt", "b.txt", "c.txt")}
    assert len(final) == 1  # one run's set, whole
    assert sorted(p.name for p in tmp_path.iterdir()) == ["D"]
    assert seen > 0

