"""Writers for a :class:`~plazer.ranging.RangeScan`: CSV, JSON and binary PLY.

Range conventions carry through: in CSV a missing value is written ``nan`` and a no-return range ``inf``
(Python's ``float()`` reads both back); JSON has neither, so invalid values become ``null`` and each column
gets a ``status`` of ``"ok"``, ``"no_return"`` or ``"invalid"``.  The PLY holds only the valid points.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from .errors import ConfigError, InputFileError
from .ranging import RangeScan

__all__ = ["write_csv", "write_json", "write_ply", "read_ply", "scan_status", "CSV_FIELDS"]

CSV_FIELDS = ("column", "row_px", "x_m", "y_m", "z_m", "range_camera_m", "range_laser_m")


def _open(path: Path | str, mode: str):  # noqa: ANN202 - a file object
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        return open(path, mode, **({} if "b" in mode else {"newline": "", "encoding": "utf-8"}))
    except OSError as e:
        raise InputFileError(f"cannot write {path}: {e.strerror or e}") from None


def scan_status(scan: RangeScan) -> list[str]:
    """Per column: ``ok`` (finite range), ``no_return`` (+inf) or ``invalid`` (NaN)."""
    return ["ok" if math.isfinite(r) else ("no_return" if r == math.inf else "invalid")
            for r in scan.range_camera.tolist()]


def write_csv(path: Path | str, scan: RangeScan, extra: dict[str, np.ndarray] | None = None) -> None:
    """One row per image column; ``extra`` adds named per-column columns (e.g. the truth, for comparison)."""
    extra = extra or {}
    for k, v in extra.items():
        if len(v) != len(scan):
            raise ConfigError(f"extra column {k!r} has {len(v)} values for {len(scan)} columns")
    cols = [scan.columns, scan.rows, scan.points[:, 0], scan.points[:, 1], scan.points[:, 2],
            scan.range_camera, scan.range_laser, *extra.values()]
    with _open(path, "w") as f:
        w = csv.writer(f)
        w.writerow([*CSV_FIELDS, *extra])
        for i in range(len(scan)):
            vals = [repr(float(c[i])) for c in cols]
            vals[0] = str(int(scan.columns[i])) if float(scan.columns[i]).is_integer() else vals[0]
            w.writerow(vals)


def json_number(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def write_json(path: Path | str, scan: RangeScan, meta: dict | None = None) -> None:
    """The scan as one JSON object: ``meta`` (e.g. the demo summary) plus per-column arrays."""
    obj = dict(meta or {})
    obj["scan"] = {
        "columns": [float(c) for c in scan.columns],
        "status": scan_status(scan),
        "row_px": [json_number(r) for r in scan.rows.tolist()],
        "range_camera_m": [json_number(r) for r in scan.range_camera.tolist()],
        "range_laser_m": [json_number(r) for r in scan.range_laser.tolist()],
        "points_m": [None if not np.all(np.isfinite(p)) else [float(v) for v in p] for p in scan.points],
    }
    with _open(path, "w") as f:
        json.dump(obj, f, indent=1, allow_nan=False)
        f.write("\n")


_PLY_DTYPE = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("red", "u1"), ("green", "u1"),
                       ("blue", "u1"), ("column", "<u2"), ("range", "<f4")])


def write_ply(path: Path | str, scan: RangeScan, colors: np.ndarray | None = None) -> int:
    """Binary little-endian PLY of the valid points (x, y, z, rgb, column, range); returns how many."""
    ok = np.all(np.isfinite(scan.points), axis=1)
    n = int(ok.sum())
    v = np.zeros(n, dtype=_PLY_DTYPE)
    p = scan.points[ok]
    v["x"], v["y"], v["z"] = p[:, 0], p[:, 1], p[:, 2]
    if colors is None:
        colors = np.tile(np.array([255, 40, 40], dtype=np.uint8), (len(scan), 1))
    c = np.asarray(colors, dtype=np.uint8)[ok]
    v["red"], v["green"], v["blue"] = c[:, 0], c[:, 1], c[:, 2]
    v["column"] = np.round(scan.columns[ok]).astype(np.uint16)
    v["range"] = scan.range_camera[ok]
    header = (
        "ply\nformat binary_little_endian 1.0\ncomment PLazeR scan, camera frame (x right, y down, z forward), m\n"
        f"element vertex {n}\nproperty float x\nproperty float y\nproperty float z\n"
        "property uchar red\nproperty uchar green\nproperty uchar blue\n"
        "property ushort column\nproperty float range\nend_header\n"
    )
    with _open(path, "wb") as f:
        f.write(header.encode("ascii"))
        f.write(v.tobytes())
    return n


def read_ply(path: Path | str) -> np.ndarray:
    """Read back a PLY written by :func:`write_ply` (structured array); for tests and tools."""
    data = Path(path).read_bytes()
    end = data.find(b"end_header\n")
    if not data.startswith(b"ply\n") or end < 0:
        raise InputFileError(f"{path} is not a PLY file")
    header = data[:end].decode("ascii").splitlines()
    if "format binary_little_endian 1.0" not in header:
        raise InputFileError(f"{path}: only binary little-endian PLY is supported")
    n = next(int(h.split()[2]) for h in header if h.startswith("element vertex"))
    body = data[end + len(b"end_header\n"):]
    if len(body) != n * _PLY_DTYPE.itemsize:
        raise InputFileError(f"{path}: expected {n} vertices ({n * _PLY_DTYPE.itemsize} bytes), got {len(body)}")
    return np.frombuffer(body, dtype=_PLY_DTYPE)
