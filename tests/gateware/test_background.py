"""The pipeline's background store in Amaranth's simulator against plazer.model bit for bit: a laser-off frame
kept, then laser-on frames with it subtracted, under random valid/ready stalls."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from plazer.gateware import LaserLinePipeline
from plazer.sim.frames import lined_frame
from plazer.sim.pipeline import Background, SetConfig, config_value, frame_pixels, results_to_windows, simulate

from plazer import model, spec
from plazer.spec import BackgroundMode, Geometry, Window, WindowAxis


def _run(frames: list[tuple[BackgroundMode, np.ndarray]], cfg: model.Config, windows: list[Window] | None,
         taps: int, size: tuple[int, int], **kw: object) -> list[tuple[model.Positions, ...]]:
    h, w = frames[0][1].shape[:2]
    wins = [Window.full(w, h)] if windows is None else windows
    geometry = Geometry(*size)
    items: list = [SetConfig(config_value(cfg, w, h, taps, windows=wins, geometry=geometry))]
    for mode, frame in frames:
        items += [Background(mode), *frame_pixels(frame)]
    dut = LaserLinePipeline(taps=taps, max_width=size[0], max_height=size[1], background=True)
    r = simulate(items, dut=dut, **kw)
    assert not any(r.errors.values()), r.errors
    assert len(r.frames) == len(frames)
    return [results_to_windows(beats, wins, geometry.pos_frac_bits) for beats in r.frames]


def _expected(frames: list[tuple[BackgroundMode, np.ndarray]], cfg: model.Config,
              windows: list[Window] | None, size: tuple[int, int]) -> list[tuple[model.Positions, ...]]:
    """What the store does, frame by frame: the kept frame is the last STORE frame's (zeros before any)."""
    kept = np.zeros_like(frames[0][1])
    out = []
    for mode, frame in frames:
        bg = kept if mode == BackgroundMode.SUBTRACT else None
        out.append(model.process_windows(frame, cfg, windows, geometry=Geometry(*size), background=bg))
        if mode == BackgroundMode.STORE:
            kept = frame
    return out


def _lit_pair(rng: np.random.Generator, height: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    """A laser-off frame (ambient light with a bright lamp that passes the threshold) and the same scene lit."""
    off = rng.integers(0, 60, (height, width, 3), dtype=np.uint8)
    off[1:4, 1:4, 0] = 250  # the lamp: brighter than the line, so without the store it wins
    on = lined_frame(rng, height, width)
    return off, np.maximum(on, off)


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31), height=st.integers(6, 14), width=st.integers(8, 18),
       stall=st.sampled_from([0.0, 0.3]), luma=st.booleans())
def test_kept_frame_is_subtracted_bit_exact(seed: int, height: int, width: int, stall: float, luma: bool) -> None:
    rng = np.random.default_rng(seed)
    off, on = _lit_pair(rng, height, width)
    weights = spec.LUMA_CHANNEL_WEIGHTS if luma else spec.DEFAULT_CHANNEL_WEIGHTS
    cfg = model.Config.from_sigma(1.0, 3, threshold=20, min_weight=2, channel_weights=weights)
    frames = [(BackgroundMode.SUBTRACT, on), (BackgroundMode.STORE, off), (BackgroundMode.SUBTRACT, on),
              (BackgroundMode.OFF, on), (BackgroundMode.SUBTRACT, lined_frame(rng, height, width))]
    size = (max(width, 8) + 3, max(height, 8) + 2)  # a store larger than the frames: indices are per frame
    got = _run(frames, cfg, None, 3, size, in_stall=stall, out_stall=stall, seed=seed)
    assert got == _expected(frames, cfg, None, size)


def test_subtraction_removes_a_lamp_brighter_than_the_line() -> None:
    """Without the store a lamp brighter than the line wins the strongest segment of its columns; with the
    laser-off frame subtracted, every column finds the line."""
    rng = np.random.default_rng(5)
    rows = np.arange(12)[:, None]
    off = rng.integers(0, 30, (12, 16, 3), dtype=np.uint8)
    off[1:4, 2:7, 0] = 250
    line = (180 * np.exp(-((rows - 8.0) ** 2) / 2.0)).astype(np.uint8)
    on = off.copy()
    on[:, :, 0] = np.maximum(off[:, :, 0], line)  # lit: the line where it is brighter than the scene
    cfg = model.Config.from_sigma(1.0, 3, threshold=40, min_weight=2)
    windows = [Window(0, 0, 16, 12, WindowAxis.COLS)]
    frames = [(BackgroundMode.STORE, off), (BackgroundMode.SUBTRACT, on), (BackgroundMode.OFF, on)]
    got = _run(frames, cfg, windows, 3, (16, 12), out_stall=0.2, seed=2)
    assert got == _expected(frames, cfg, windows, (16, 12))
    subtracted, plain = got[1][0].columns[1:-1] / 64, got[2][0].columns[1:-1] / 64
    assert np.abs(subtracted - 8.0).max() < 0.3
    assert np.abs(plain[1:6] - 2.0).max() < 0.5  # columns 2..6: the lamp


def test_store_size_is_bounded() -> None:
    with pytest.raises(ValueError, match="at most 307200 pixels"):
        LaserLinePipeline(taps=3, max_width=1280, max_height=720, background=True)
    assert "background" not in LaserLinePipeline(taps=3, max_width=16, max_height=16).signature.members
