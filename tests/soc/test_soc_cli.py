"""``plazer sim``: JSON facts of a small run, and bad input as one-line errors (exit 2)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from plazer.cli import main


def test_sim_small_image_amaranth_json(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    rng = np.random.default_rng(3)
    img = rng.integers(0, 40, size=(10, 14, 3), dtype=np.uint8)
    img[5, :, 0] = 255
    p = tmp_path / "f.npy"
    np.save(p, img)
    rc = main(["sim", str(p), "--backend", "amaranth", "--json", "--taps", "3", "--threshold", "30"])
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert rc == 0
    assert out["backend"] == "amaranth" and out["bit_exact"] is True
    assert out["pixels"] == 140 and out["cycles"] >= 140 and out["wall_s"] > 0
    assert {"backend", "bit_exact", "cycles", "pixels", "wall_s"} <= out.keys()


@pytest.mark.parametrize("argv,msg", [
    (["sim"], "either an IMAGE or --scene"),
    (["sim", "x.png", "--scene", "demo"], "either an IMAGE or --scene"),
    (["sim", "/nonexistent.png"], "nonexistent"),
    (["sim", "--scene", "demo", "--taps", "15", "--device-taps", "7"], "exceeds --device-taps"),
    (["sim", "--scene", "demo", "--taps", "4"], "taps"),
    (["sim", "--scene", "demo", "--device-taps", "8"], "--device-taps must be odd"),
])
def test_sim_bad_input_exits_2(argv: list[str], msg: str, capsys: pytest.CaptureFixture) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert msg in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_sim_frame_too_large(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    p = tmp_path / "big.npy"
    np.save(p, np.zeros((481, 10, 3), dtype=np.uint8))
    assert main(["sim", str(p), "--backend", "amaranth"]) == 2
    assert "480" in capsys.readouterr().err
