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
