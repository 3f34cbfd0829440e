"""Spec-1 regression: a 640x480 build must give exactly the positions the spec-1 pipeline gave.

``tests/data/golden_spec1.npz`` was written by the spec-1 model (Q10.6 positions, the 640x480 maximum
fixed in the spec) and checked against its gateware; spec 2 made the frame geometry a build parameter and
derives the position format from it, so this file is what proves the default build did not move by a bit.
Regenerate it only for a deliberate change of the spec-1 arithmetic: ``python tests/test_golden_spec1.py``.

The frames are the demo scene (stored: the renderer may change, the positions of this picture may not), a
seeded random frame (regenerated, its digest stored so a changed generator is caught rather than blamed on
the pipeline) and an edge case built from integers: saturated columns, a line on the frame's edge rows,
lit border bands.
"""

from __future__ import annotations

import hashlib
import sys
from pathlib import Path

import numpy as np
import pytest

from plazer import model, spec

GOLDEN = Path(__file__).parent / "data" / "golden_spec1.npz"
#: the small crop the gateware test runs on a 640x480 build: rows and columns of the demo frame
CROP = (slice(408, 432), slice(300, 324))


def configs() -> dict[str, model.Config]:
    """Configurations covering every mode, both kernel lengths' extremes and the all-lit special case."""
    return {
        "demo": model.Config.from_sigma(1.5, 7, threshold=80),
        "default": model.Config(),
        "all_luma": model.Config.from_sigma(1.0, 5, threshold=40, min_weight=0,
                                            segment_mode=spec.SegmentMode.ALL,
                                            channel_weights=spec.LUMA_CHANNEL_WEIGHTS),
        "binary": model.Config.from_sigma(2.0, 9, threshold=100, min_weight=3,
                                          weight_mode=spec.WeightMode.BINARY),
        "k15": model.Config.from_sigma(2.5, 15, threshold=30, min_weight=500),
        "all_lit": model.Config.from_sigma(1.5, 3, threshold=0, min_weight=0,
                                           weight_mode=spec.WeightMode.BINARY),
    }


def random_frame() -> np.ndarray:
    return np.random.default_rng(20261215).integers(0, 256, (480, 640, 3), dtype=np.uint8)


def edge_frame() -> np.ndarray:
    """Integer-built worst cases: saturated columns (the largest sums), lines on the first and last rows and
    columns, a line in the left border band, and a column lit in two runs of equal weight (tie rule)."""
    f = np.zeros((480, 640, 3), dtype=np.uint8)
    f[:, 600:, :] = 255  # whole columns saturated: S0, S1 at their largest
    f[0:3, :, 0] = 255  # a line on the top edge
    f[477:, :300, 0] = 255  # and on the bottom edge
    f[:, 0:4, 0] = 200  # a vertical line in the left border band
    f[:, 636:, 1] = 255
    f[100:104, 320:360, 0] = 180  # two equal runs in these columns: the first must win
    f[300:304, 320:360, 0] = 180
    f[200:400, 100, 0] = 255  # a single bright column
    x = np.arange(640)
    f[(240 + (x % 37) - 18), x, 0] = 250  # a jagged one-pixel line
    return f


def frames() -> dict[str, np.ndarray]:
    data = np.load(GOLDEN)
    return {"demo": data["frame_demo"], "random": random_frame(), "edge": edge_frame()}


def _write() -> None:  # pragma: no cover - run by hand against the spec-1 pipeline
    from plazer.sim.pipeline import simulate_frame

    from plazer import scene

    fs = {"demo": scene.render_demo(0).frame, "random": random_frame(), "edge": edge_frame()}
    out: dict[str, np.ndarray] = {"frame_demo": fs["demo"],
                                  "random_sha256": np.frombuffer(hashlib.sha256(fs["random"]).digest(), np.uint8)}
    for fname, frame in fs.items():
        for cname, cfg in configs().items():
            p = model.process(frame, cfg)
            assert p == model.process_reference(frame, cfg)
            out[f"{fname}/{cname}/columns"], out[f"{fname}/{cname}/rows"] = p.columns, p.rows
    crop = np.ascontiguousarray(fs["demo"][CROP])
    for cname in ("demo", "binary"):
        cfg = configs()[cname]
        p = model.process(crop, cfg)
        got = simulate_frame(crop, cfg, taps=cfg.taps, max_width=640, max_height=480)
        assert got == p
        out[f"crop/{cname}/columns"], out[f"crop/{cname}/rows"] = p.columns, p.rows
    np.savez_compressed(GOLDEN, **out)


def _expected(data: object, key: str) -> model.Positions:
    return model.Positions(columns=data[f"{key}/columns"], rows=data[f"{key}/rows"])


def test_random_frame_is_the_stored_one() -> None:
    data = np.load(GOLDEN)
    assert hashlib.sha256(random_frame()).digest() == data["random_sha256"].tobytes()


@pytest.mark.parametrize("cname", list(configs()))
@pytest.mark.parametrize("fname", ["demo", "random", "edge"])
@pytest.mark.usefixtures("fast_path")
def test_model_gives_spec1_positions(fname: str, cname: str) -> None:
    data = np.load(GOLDEN)
    frame = frames()[fname]
    cfg = configs()[cname]
    exp = _expected(data, f"{fname}/{cname}")
    assert model.process(frame, cfg) == exp
    assert model.process(frame, cfg, geometry=spec.DEFAULT_GEOMETRY) == exp
    (win,) = model.process_windows(frame, cfg)
    assert np.array_equal(win.columns, exp.columns) and np.array_equal(win.rows, exp.rows)


@pytest.mark.parametrize("cname", ["demo", "binary"])
def test_reference_gives_spec1_positions(cname: str) -> None:
    data = np.load(GOLDEN)
    cfg = configs()[cname]
    assert model.process_reference(frames()["demo"], cfg) == _expected(data, f"demo/{cname}")


@pytest.mark.parametrize("cname", ["demo", "binary"])
def test_gateware_640x480_build_gives_spec1_positions(cname: str) -> None:
    """A small frame on a pipeline built for 640x480: the position format and sums of the spec-1 build."""
    from plazer.sim.pipeline import simulate_frame

    data = np.load(GOLDEN)
    crop = np.ascontiguousarray(frames()["demo"][CROP])
    cfg = configs()[cname]
    got = simulate_frame(crop, cfg, taps=cfg.taps, max_width=640, max_height=480)
    assert got == _expected(data, f"crop/{cname}")


if __name__ == "__main__":  # pragma: no cover
    _write()
    sys.exit(0)
