"""The whole pipeline in Amaranth's simulator against plazer.model, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from plazer.gateware.layouts import ErrorLayout
from plazer.sim.pipeline import (
    Abort,
    ClearErrors,
    Idle,
    Pixel,
    SetConfig,
    config_value,
    frame_pixels,
    results_to_positions,
    simulate,
    simulate_frame,
)

from plazer import model, spec

NO_ERRORS = dict.fromkeys(ErrorLayout.members, 0)


def laser_frame(rng: np.random.Generator, height: int, width: int, *, reflection: bool = True) -> np.ndarray:
    """Noisy ambient with a bright wavy line and (optionally) a weaker second line: a small demo-like frame."""
    f = rng.integers(0, 50, (height, width, 3), dtype=np.uint8)
    rows = np.arange(height)[:, None]
    centre = (height - 1) * rng.uniform(0.2, 0.8) + 1.5 * np.sin(np.arange(width) / 3.0 + rng.uniform(0, 6))
    line = 250 * np.exp(-((rows - centre[None, :]) ** 2) / 2.0)
    if reflection:
        line += 120 * np.exp(-((rows - (centre[None, :] + height / 3)) ** 2) / 1.5)
    f[:, :, 0] = np.clip(f[:, :, 0] + line, 0, 255).astype(np.uint8)
    return f


def check(frame: np.ndarray, cfg: model.Config, taps: int, **kw: object) -> None:
    got = simulate_frame(frame, cfg, taps=taps, **kw)
    exp = model.process(frame, cfg.padded(taps))
    assert got == exp, f"\ncols {got.columns}\n  vs {exp.columns}\nrows {got.rows}\n  vs {exp.rows}"
    assert exp == model.process_reference(frame, cfg.padded(taps))


configs = st.builds(
    lambda sigma, taps, thr, mw, wm, sm, cw: model.Config.from_sigma(
        sigma, taps=taps, threshold=thr, min_weight=mw, weight_mode=wm, segment_mode=sm, channel_weights=cw
    ),
    sigma=st.floats(0.5, 3.0),
    taps=st.sampled_from([3, 5, 7]),
    thr=st.integers(0, 120),
    mw=st.integers(0, 300),
    wm=st.sampled_from(list(spec.WeightMode)),
    sm=st.sampled_from(list(spec.SegmentMode)),
    cw=st.sampled_from([(256, 0, 0), (77, 150, 29), (200, 60, 0)]),
)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cfg=configs, height=st.integers(1, 14), width=st.integers(1, 16), seed=st.integers(0, 2**31),
       stall=st.sampled_from([0.0, 0.3]))
def test_random_frames_k3_k7(cfg: model.Config, height: int, width: int, seed: int, stall: float) -> None:
    taps = 7 if cfg.taps > 3 else 3
    if cfg.taps > taps:
        cfg = model.Config.from_sigma(1.0, taps=taps, threshold=cfg.threshold, min_weight=cfg.min_weight,
                                      weight_mode=cfg.weight_mode, segment_mode=cfg.segment_mode)
    rng = np.random.default_rng(seed)
    check(laser_frame(rng, height, width), cfg, taps, in_stall=stall, out_stall=stall, seed=seed)


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cfg=configs, height=st.integers(14, 22), width=st.integers(14, 24), seed=st.integers(0, 2**31))
def test_random_frames_k15(cfg: model.Config, height: int, width: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    check(laser_frame(rng, height, width), cfg, 15, in_stall=0.2, out_stall=0.4, seed=seed)


@pytest.mark.parametrize("taps", [3, 15])
@pytest.mark.parametrize("wm", list(spec.WeightMode))
@pytest.mark.parametrize("sm", list(spec.SegmentMode))
def test_every_mode(taps: int, wm: spec.WeightMode, sm: spec.SegmentMode) -> None:
    rng = np.random.default_rng(taps + 2 * wm + 4 * sm)
    cfg = model.Config.from_sigma(1.5, taps=min(taps, 7), threshold=60, min_weight=2, weight_mode=wm,
                                  segment_mode=sm)
    check(laser_frame(rng, 20, 21), cfg, taps, in_stall=0.25, out_stall=0.25, seed=taps)


EDGE = {
    "dark": lambda h, w: np.zeros((h, w, 3), np.uint8),
    "saturated": lambda h, w: np.full((h, w, 3), 255, np.uint8),
}


@pytest.mark.parametrize("taps", [3, 15])
@pytest.mark.parametrize("kind", ["dark", "saturated", "row0", "lastrow", "all_lit"])
def test_edge_cases(taps: int, kind: str) -> None:
    h, w = 18, 19
    cfg = model.Config.from_sigma(1.2, taps=3, threshold=30, min_weight=1)
    if kind in EDGE:
        frame = EDGE[kind](h, w)
    else:
        frame = np.full((h, w, 3), 10, np.uint8)
        if kind == "row0":
            frame[0] = 255
        elif kind == "lastrow":
            frame[-1] = 255
        else:  # binary mode with threshold 0: every pixel, border band included, has weight 1
            frame = laser_frame(np.random.default_rng(3), h, w)
            cfg = model.Config.from_sigma(1.2, taps=3, threshold=0, min_weight=5, weight_mode=spec.WeightMode.BINARY)
    check(frame, cfg, taps)


@pytest.mark.parametrize("shape", [(1, 1), (1, 9), (9, 1), (2, 3), (5, 7), (3, 40)])
@pytest.mark.parametrize("lit", [False, True])
def test_tiny_frames(shape: tuple, lit: bool) -> None:
    """One-pixel-wide/high frames and frames smaller than the kernel: all border band, yet a result each."""
    frame = np.full((*shape, 3), 200, np.uint8)
    thr, wm = (0, spec.WeightMode.BINARY) if lit else (30, spec.WeightMode.SUBPIXEL)
    cfg = model.Config.from_sigma(1.0, taps=3, threshold=thr, min_weight=1, weight_mode=wm)
    check(frame, cfg, 3)


def test_back_to_back_frames_change_config() -> None:
    """Frames streamed with no gap, each with its own config and size: each must come out exact."""
    rng = np.random.default_rng(11)
    taps = 7
    jobs = [
        (laser_frame(rng, 12, 15), model.Config.from_sigma(1.0, taps=3, threshold=40)),
        (laser_frame(rng, 9, 20), model.Config.from_sigma(2.0, taps=7, threshold=20, weight_mode=1)),
        (laser_frame(rng, 3, 4), model.Config.from_sigma(1.0, taps=5, threshold=0, weight_mode=1, min_weight=0)),
        (laser_frame(rng, 2, 2), model.Config.from_sigma(1.0, taps=3, threshold=10, segment_mode=0)),
        (laser_frame(rng, 14, 11), model.Config.from_sigma(1.5, taps=7, threshold=50, min_weight=100)),
    ]
    items: list = []
    for frame, cfg in jobs:
        items += [SetConfig(config_value(cfg, frame.shape[1], frame.shape[0], taps)), *frame_pixels(frame)]
    r = simulate(items, taps=taps, max_width=32, max_height=32, out_stall=0.3, seed=2)
    assert r.errors == NO_ERRORS
    assert len(r.frames) == len(jobs)
    for beats, (frame, cfg) in zip(r.frames, jobs):
        assert results_to_positions(beats, frame.shape[1], frame.shape[0]) == model.process(frame, cfg.padded(taps))


def _px(frame: np.ndarray) -> list:
    return list(frame_pixels(frame))


def _line_bad(frame: np.ndarray, case: str) -> list:
    """A malformed version of ``frame`` as a pixel list."""
    px = _px(frame)
    h, w = frame.shape[:2]
    if case == "short_line":  # line 2 ends one pixel early
        k = 2 * w + w - 2
        px[k] = Pixel(px[k].r, px[k].g, px[k].b, False, True)
        del px[k + 1]
    elif case == "long_line":  # line 1 has one pixel too many
        k = w + w - 1
        px[k] = Pixel(px[k].r, px[k].g, px[k].b, False, False)
        px.insert(k + 1, Pixel(1, 2, 3, False, True))
    elif case == "no_sof":  # the whole frame without its start-of-frame
        px[0] = Pixel(px[0].r, px[0].g, px[0].b, False, px[0].last)
    elif case == "sof_mid_frame":  # only 3 lines, then the next frame starts
        px = px[: 3 * w + 2]
    elif case == "extra_line":  # one more line than configured
        px += _px(frame[:1])[:]
        px = px[: h * w] + [Pixel(p.r, p.g, p.b, False, p.last) for p in px[h * w :]]
    return px


@pytest.mark.parametrize("case", ["short_line", "long_line", "no_sof", "sof_mid_frame", "extra_line", "abort",
                                  "bad_config"])
def test_malformed_then_good(case: str) -> None:
    rng = np.random.default_rng(5)
    taps = 3
    cfg = model.Config.from_sigma(1.0, taps=3, threshold=40)
    bad, good = laser_frame(rng, 10, 12), laser_frame(rng, 10, 12)
    cv = config_value(cfg, 12, 10, taps)
    items: list = [SetConfig(cv)]
    expected_frames = [good]
    if case == "abort":
        items += _px(bad)[:30] + [Abort()] + _px(bad)[30:]
        expected = dict(NO_ERRORS)
    elif case == "bad_config":
        items += [SetConfig({**cv, "width": 0})] + _px(bad) + [SetConfig(cv)]
        expected = {**NO_ERRORS, "bad_config": 1}
    else:
        items += _line_bad(bad, case)
        expected = {**NO_ERRORS, case: 1}
        if case == "extra_line":  # the frame itself was complete: its results are out before the extra line
            expected_frames = [bad, good]
    items += [Idle(3)] + _px(good)
    r = simulate(items, taps=taps, max_width=16, max_height=16, in_stall=0.1, out_stall=0.2, seed=1)
    assert r.errors == expected
    assert len(r.frames) == len(expected_frames)
    for beats, frame in zip(r.frames, expected_frames):
        assert results_to_positions(beats, 12, 10) == model.process(frame, cfg)


def test_clear_errors_and_no_lockup() -> None:
    """After a storm of garbage, abort + clear_errors leave no flag set and the next good frame is exact."""
    rng = np.random.default_rng(9)
    cfg = model.Config.from_sigma(1.0, taps=3, threshold=40)
    good = laser_frame(rng, 8, 9)
    cv = config_value(cfg, 9, 8, 3)
    garbage = [Pixel(int(v), 0, 0, bool(v & 1), bool(v & 2)) for v in rng.integers(0, 256, 150)]
    r = simulate([SetConfig(cv), *garbage, Abort(), ClearErrors(), Idle(2), *_px(good)], taps=3, max_width=16,
                 max_height=16)
    assert r.errors == NO_ERRORS
    assert [results_to_positions(b, 9, 8) for b in r.frames[-1:]] == [model.process(good, cfg)]


@pytest.mark.parametrize("taps", [3, 7, 15])
def test_cycles_are_pixels_plus_fixed_latency(taps: int) -> None:
    """With no stalls: cycles = pixels + width + height + pipeline.latency, for any frame size."""
    from plazer.gateware.pipeline import pipeline_timing
    from plazer.sim.fullframe import run_fullframe

    rng = np.random.default_rng(taps)
    lat = pipeline_timing(taps)["latency"]
    for h, w in ((20, 24), (9, 40)):
        frame = laser_frame(rng, h, w)
        cfg = model.Config.from_sigma(1.0, taps=3, threshold=40)
        r = run_fullframe(frame, cfg, taps, progress=False)
        assert r["positions"] == model.process(frame, cfg.padded(taps))
        assert r["cycles"] == h * w + w + h + lat
