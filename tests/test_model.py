"""The reference model: hand-computed frames for every stage, properties, and the fast path against the spec."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from plazer import model, spec
from plazer.errors import ConfigError, FrameError

pytestmark = pytest.mark.usefixtures("fast_path")  # every test over both fast paths


def rgb(gray: np.ndarray) -> np.ndarray:
    g = np.asarray(gray, dtype=np.uint8)
    return np.stack([g, g, g], axis=-1)


# ---------------------------------------------------------------------------------------------------------------
# kernel_from_sigma


def test_kernel_hand_values() -> None:
    # sigma 1.5, 7 taps: g = exp(-d^2/4.5) = 1, .8007, .4111, .1353; total 3.6941; x1024, side taps rounded
    assert model.kernel_from_sigma(1.5, 7) == (38, 114, 222, 276, 222, 114, 38)


@given(sigma=st.floats(0.05, 100), taps=st.sampled_from(range(3, 16, 2)), shift=st.integers(6, 11))
def test_kernel_symmetric_monotone_and_sums_to_power_of_two(sigma: float, taps: int, shift: int) -> None:
    k = model.kernel_from_sigma(sigma, taps, shift)
    assert len(k) == taps
    assert k == k[::-1]
    assert sum(k) == 1 << shift
    assert all(0 <= c <= spec.COEF_MAX for c in k)
    half = taps // 2
    assert list(k[half:]) == sorted(k[half:], reverse=True)  # a Gaussian never rises away from its centre


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"sigma": 1.0, "taps": 4}, "odd"),
        ({"sigma": 1.0, "taps": 17}, "odd and in 3..15"),
        ({"sigma": 1.0, "taps": 1}, "3..15"),
        ({"sigma": 0.0, "taps": 7}, "sigma"),
        ({"sigma": -1.0, "taps": 7}, "sigma"),
        ({"sigma": float("nan"), "taps": 7}, "sigma"),
        ({"sigma": 1.0, "taps": 7.0}, "integer"),
    ],
)
def test_kernel_rejects_impossible_parameters(kwargs: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        model.kernel_from_sigma(**kwargs)


# ---------------------------------------------------------------------------------------------------------------
# stages, hand-computed


def test_intensity_weights_and_clamp() -> None:
    f = np.array([[[100, 50, 10], [255, 255, 255]]], dtype=np.uint8)
    assert model.intensity(f, (256, 0, 0)).tolist() == [[100, 255]]
    assert model.intensity(f, (0, 256, 0)).tolist() == [[50, 255]]
    # (77*100 + 150*50 + 29*10) >> 8 = 15490 >> 8 = 60; white: 256*255 >> 8 = 255
    assert model.intensity(f, (77, 150, 29)).tolist() == [[60, 255]]
    # weights past a sum of 256 saturate instead of wrapping: 100+50+10 = 160; white: 765 -> 255
    assert model.intensity(f, (256, 256, 256)).tolist() == [[160, 255]]


def test_blur_hand_computed_3_taps() -> None:
    k, shift = (1, 2, 1), 2
    img = np.zeros((3, 5), dtype=np.uint8)
    img[1, 2] = 100
    v = model.blur_vertical(img, k, shift)
    # only row 1 has a complete vertical window; (2*100 + 2) >> 2 = 50 at column 2, 0 elsewhere
    assert v.tolist() == [[0] * 5, [0, 0, 50, 0, 0], [0] * 5]
    b = model.blur_horizontal(v, k, shift)
    # columns 1..3 are valid: (1*50 + 2) >> 2 = 13, (2*50 + 2) >> 2 = 25
    assert b.tolist() == [[0] * 5, [0, 13, 25, 13, 0], [0] * 5]
    assert np.array_equal(model.blur(img, k, shift), b)


def test_blur_rounding_is_half_up() -> None:
    k, shift = (1, 2, 1), 2
    img = np.array([[0], [1], [1]], dtype=np.uint8)  # (0 + 2 + 1 + 2) >> 2 = 1 (3/4 rounds up)
    assert model.blur_vertical(img, k, shift)[1, 0] == 1
    img = np.array([[0], [1], [0]], dtype=np.uint8)  # (2 + 2) >> 2 = 1 (exactly 1/2 rounds up)
    assert model.blur_vertical(img, k, shift)[1, 0] == 1
    img = np.array([[1], [0], [0]], dtype=np.uint8)  # (1 + 2) >> 2 = 0 (1/4 rounds down)
    assert model.blur_vertical(img, k, shift)[1, 0] == 0


def test_blur_saturates() -> None:
    img = np.full((3, 3), 255, dtype=np.uint8)
    assert model.blur_vertical(img, (4095, 4095, 4095), 0)[1, 1] == 255


def test_blur_frame_smaller_than_kernel_is_dark() -> None:
    img = np.full((6, 20), 200, dtype=np.uint8)
    assert not model.blur(img, model.kernel_from_sigma(2.0, 7), 10).any()


def test_weight_modes() -> None:
    b = np.array([[0, 9, 10, 11, 255]], dtype=np.uint8)
    assert model.weight(b, 10, spec.WeightMode.SUBPIXEL).tolist() == [[0, 0, 0, 1, 245]]
    assert model.weight(b, 10, spec.WeightMode.BINARY).tolist() == [[0, 0, 1, 1, 1]]


def test_positions_hand_computed() -> None:
    # weights 1, 3 at rows 4, 5: S0 = 4, S1 = 19; (19*64 + 2) // 4 = 304 = 4.75 px
    assert model.positions_from_sums([4], [19], 0).tolist() == [304]
    # rounding half up: S0 = 3, S1 = 1 -> (64 + 1) // 3 = 21 (21.33); S0 = 2, S1 = 1 -> 32
    assert model.positions_from_sums([3, 2], [1, 1], 0).tolist() == [21, 32]
    # below min_weight, and zero weight with min_weight 0: sentinel
    assert model.positions_from_sums([4, 0], [19, 0], 5).tolist() == [spec.POS_NO_RETURN] * 2
    assert model.positions_from_sums([0], [0], 0).tolist() == [spec.POS_NO_RETURN]


def test_largest_position_fits() -> None:
    s0 = np.array([1]) * spec.WEIGHT_MAX
    pos = model.positions_from_sums(s0, s0 * (spec.DEFAULT_GEOMETRY.max_width - 1), 0)
    assert pos[0] == (spec.DEFAULT_GEOMETRY.max_width - 1) * spec.DEFAULT_GEOMETRY.pos_scale < spec.POS_NO_RETURN


def test_strongest_segment_hand_computed() -> None:
    w = np.zeros((12, 1), dtype=np.uint8)
    w[1:3, 0] = [5, 5]  # run A: S0 10
    w[6:9, 0] = [2, 9, 2]  # run B: S0 13, centred on row 7
    w[10, 0] = 13  # run C: S0 13 too, but later: the first maximum wins
    s0, s1 = model.strongest_segment_sums(w, axis=0)
    assert (s0[0], s1[0]) == (13, 2 * 6 + 9 * 7 + 2 * 8)
    s0_all, s1_all = model.centroid_sums(w, axis=0)
    assert s0_all[0] == 36


def test_process_two_lines_strongest_vs_all() -> None:
    h, w = 40, 16
    frame = np.zeros((h, w), dtype=np.uint8)
    frame[10, :] = 250  # the laser
    frame[30, :] = 120  # a weaker reflection
    cfg = dict(kernel=(1, 2, 1), shift=2, threshold=20, min_weight=1)
    strong = model.process(rgb(frame), model.Config(segment_mode=spec.SegmentMode.STRONGEST, **cfg))
    every = model.process(rgb(frame), model.Config(segment_mode=spec.SegmentMode.ALL, **cfg))
    inner = slice(1, w - 1)
    assert np.all(strong.columns[inner] == 10 * spec.DEFAULT_GEOMETRY.pos_scale)
    # all segments: laser rows 9..11 weigh 43+105+43 = 191, reflection rows 29..31 weigh 10+40+10 = 60, so
    # S1 = 191*10 + 60*30 = 3710 and the position is dragged to (3710*64 + 125) // 251 = 946 (14.78 px)
    assert np.all(every.columns[inner] == 946)
    assert strong.columns[0] == strong.columns[-1] == spec.POS_NO_RETURN  # border band


# ---------------------------------------------------------------------------------------------------------------
# properties


@st.composite
def frames(draw: st.DrawFn, max_side: int = 24) -> np.ndarray:
    h = draw(st.integers(1, max_side))
    w = draw(st.integers(1, max_side))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    kind = draw(st.sampled_from(["noise", "binary", "line"]))
    if kind == "noise":
        return rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
    if kind == "binary":
        return (rng.random((h, w, 3)) > 0.7).astype(np.uint8) * 255
    rows = np.arange(h)[:, None]
    centre = rng.uniform(0, h - 1, size=(1, w))
    img = 255 * np.exp(-((rows - centre) ** 2) / (2 * rng.uniform(0.5, 3) ** 2)) + rng.normal(0, 3, (h, w))
    return rgb(np.clip(img, 0, 255).astype(np.uint8))


@st.composite
def configs(draw: st.DrawFn) -> model.Config:
    taps = draw(st.sampled_from(range(3, 16, 2)))
    common = dict(
        threshold=draw(st.integers(0, 255)),
        min_weight=draw(st.integers(0, 300)),
        channel_weights=tuple(draw(st.lists(st.integers(0, 256), min_size=3, max_size=3))),
        weight_mode=draw(st.sampled_from(list(spec.WeightMode))),
        segment_mode=draw(st.sampled_from(list(spec.SegmentMode))),
    )
    if draw(st.booleans()):
        half = draw(st.lists(st.integers(0, spec.COEF_MAX), min_size=taps // 2 + 1, max_size=taps // 2 + 1))
        return model.Config(kernel=half[:0:-1] + half, shift=draw(st.integers(0, spec.SHIFT_MAX)), **common)
    return model.Config.from_sigma(draw(st.floats(0.2, 6)), taps, shift=draw(st.integers(6, 11)), **common)


@settings(max_examples=300, deadline=None)
@given(frame=frames(), config=configs())
def test_fast_model_equals_plain_spec(frame: np.ndarray, config: model.Config) -> None:
    assert model.process(frame, config) == model.process_reference(frame, config)


@settings(max_examples=100, deadline=None)
@given(frame=frames(max_side=16), config=configs(), dy=st.integers(0, 5), dx=st.integers(0, 5))
def test_centroid_shift_invariance(frame: np.ndarray, config: model.Config, dy: int, dx: int) -> None:
    """Moving the scene by whole pixels on a dark canvas moves every position by exactly as much."""
    h, w = frame.shape[:2]
    m = config.taps  # margin wider than the border band, so no lit pixel meets the frame edge
    cfg = model.Config(**{**config.__dict__, "threshold": max(config.threshold, 1)})  # dark pixels stay unlit

    def placed(oy: int, ox: int) -> np.ndarray:
        canvas = np.zeros((h + 2 * m + 5, w + 2 * m + 5, 3), dtype=np.uint8)
        canvas[m + oy : m + oy + h, m + ox : m + ox + w] = frame
        return canvas

    a, b = model.process(placed(0, 0), cfg), model.process(placed(dy, dx), cfg)
    for pa, pb, d, n in ((a.columns, b.columns, dy, dx), (a.rows, b.rows, dx, dy)):
        moved = pb[n:]
        src = pa[: len(pa) - n]
        valid = src != spec.POS_NO_RETURN
        assert np.array_equal(moved[valid], src[valid] + d * spec.DEFAULT_GEOMETRY.pos_scale)
        assert np.all(moved[~valid] == spec.POS_NO_RETURN)


@given(h=st.integers(1, 40), w=st.integers(1, 40), level=st.integers(0, 255), config=configs())
def test_sentinel_when_dark(h: int, w: int, level: int, config: model.Config) -> None:
    cfg = model.Config(**{**config.__dict__, "threshold": 255, "weight_mode": spec.WeightMode.SUBPIXEL})
    out = model.process(np.full((h, w, 3), level, dtype=np.uint8), cfg)
    assert np.all(out.columns == spec.POS_NO_RETURN) and np.all(out.rows == spec.POS_NO_RETURN)
    assert out.columns.shape == (w,) and out.rows.shape == (h,)


@settings(max_examples=100, deadline=None)
@given(
    main_row=st.integers(8, 20), second_row=st.integers(28, 40), main=st.integers(200, 255),
    ratio=st.floats(0.2, 0.8), width=st.integers(8, 30),
)
def test_strongest_segment_rejects_weaker_second_line(
    main_row: int, second_row: int, main: int, ratio: float, width: int
) -> None:
    img = np.zeros((48, width), dtype=np.uint8)
    img[main_row, :] = main
    img[second_row, :] = int(main * ratio)
    cfg = model.Config.from_sigma(1.0, 5, threshold=10, min_weight=1)
    alone = np.zeros_like(img)
    alone[main_row, :] = main
    with_reflection = model.process(rgb(img), cfg)
    without = model.process(rgb(alone), cfg)
    assert np.array_equal(with_reflection.columns, without.columns)
    assert np.any(with_reflection.columns != spec.POS_NO_RETURN)


# ---------------------------------------------------------------------------------------------------------------
# bad input


@pytest.mark.parametrize(
    "frame, message",
    [
        (np.zeros((4, 4), dtype=np.uint8), "shape"),
        (np.zeros((4, 4, 4), dtype=np.uint8), "shape"),
        (np.zeros((4, 4, 3), dtype=np.float32), "dtype"),
        (np.zeros((0, 4, 3), dtype=np.uint8), "0"),
        (np.zeros((4097, 4, 3), dtype=np.uint8), "4096x4096"),
        (np.zeros((4, 4097, 3), dtype=np.uint8), "4096x4096"),
        ([[1, 2, 3]], "numpy array"),
    ],
)
def test_bad_frames(frame: object, message: str) -> None:
    with pytest.raises(FrameError, match=message):
        model.process(frame)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"threshold": 256}, "threshold"),
        ({"threshold": -1}, "threshold"),
        ({"min_weight": -1}, "min_weight"),
        ({"min_weight": 1 << 20}, "min_weight"),
        ({"channel_weights": (257, 0, 0)}, "channel_weights"),
        ({"channel_weights": (1, 2)}, "channel_weights"),
        ({"kernel": (1, 2, 3)}, "symmetric"),
        ({"kernel": (1, 2, 2, 1)}, "odd"),
        ({"kernel": (1, 4096, 1)}, "coefficients"),
        ({"shift": 16}, "shift"),
        ({"weight_mode": 7}, "weight_mode"),
        ({"segment_mode": 3}, "segment_mode"),
    ],
)
def test_bad_config(kwargs: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        model.Config(**kwargs)


def test_padded_config_runs_same_filter_with_wider_border() -> None:
    cfg = model.Config.from_sigma(1.0, 3, threshold=5, min_weight=1)
    wide = cfg.padded(7)
    assert wide.kernel == (0, 0) + cfg.kernel + (0, 0)
    img = np.zeros((30, 30), dtype=np.uint8)
    img[15, :] = 200
    a, b = model.process(rgb(img), cfg), model.process(rgb(img), wide)
    assert np.array_equal(a.columns[3:-3], b.columns[3:-3])
    assert np.all(b.columns[:3] == spec.POS_NO_RETURN) and a.columns[1] != spec.POS_NO_RETURN
    with pytest.raises(ConfigError, match="does not fit"):
        wide.padded(5)


# ---------------------------------------------------------------------------------------------------------------
# the fast path's own shortcuts, each against the plain spec


@st.composite
def sparse_frames(draw: st.DrawFn, max_h: int = 64, max_w: int = 80) -> np.ndarray:
    """Dark frames with a few bright strokes and dots: the rows and band the fast path restricts itself to."""
    h = draw(st.integers(1, max_h))
    w = draw(st.integers(1, max_w))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    img = rng.integers(0, draw(st.integers(1, 80)), (h, w))  # background, partly above low thresholds
    for _ in range(draw(st.integers(1, 6))):
        r, c = int(rng.integers(0, h)), int(rng.integers(0, w))
        kind = rng.choice(3, p=[0.45, 0.45, 0.1])
        if kind == 0:
            img[r, c : c + int(rng.integers(1, w + 1))] = rng.integers(100, 256)  # horizontal stroke
        elif kind == 1:
            img[r : r + int(rng.integers(1, 4)), c] = rng.integers(100, 256)  # dot or short vertical stroke
        else:
            img[:, c] = rng.integers(100, 256)  # vertical line over the whole height
    return rgb(img.astype(np.uint8))


@settings(max_examples=150, deadline=None)
@given(frame=sparse_frames(), config=configs())
def test_fast_model_equals_plain_spec_on_sparse_frames(frame: np.ndarray, config: model.Config) -> None:
    """Strokes near the border, rows lit with dark rows between them, a band clipped by the frame edge."""
    assert model.process(frame, config) == model.process_reference(frame, config)


@settings(max_examples=200, deadline=None)
@given(
    frame=sparse_frames(),
    sigma=st.floats(0.3, 3),
    taps=st.sampled_from(range(3, 16, 2)),
    threshold=st.integers(0, 120),
    segment=st.sampled_from(list(spec.SegmentMode)),
)
def test_fast_path_configs_equal_plain_spec(
    frame: np.ndarray, sigma: float, taps: int, threshold: int, segment: spec.SegmentMode
) -> None:
    """The configurations that take the row-restricted fast path (sub-pixel, kernels from a sigma)."""
    cfg = model.Config.from_sigma(sigma, taps, threshold=threshold, min_weight=1, segment_mode=segment)
    assert model.process(frame, cfg) == model.process_reference(frame, cfg)


@settings(max_examples=100, deadline=None)
@given(
    height=st.integers(16, 48), width=st.integers(6, 40), taps=st.sampled_from([3, 5]),
    seed=st.integers(0, 2**32 - 1), segment=st.sampled_from(list(spec.SegmentMode)),
)
def test_lit_rows_in_separate_groups(height: int, width: int, taps: int, seed: int, segment: spec.SegmentMode) -> None:
    """Strokes far enough apart that the rows which can be lit form groups with dark rows between: a column's
    runs in two groups must stay two runs, so strongest and all segments differ from a merged reading."""
    rng = np.random.default_rng(seed)
    img = rng.integers(0, 30, (height, width)).astype(np.uint8)
    top = int(rng.integers(taps, height // 2 - 2))
    bottom = int(rng.integers(height // 2 + 2, height - taps))
    for r in (top, bottom):
        a = int(rng.integers(0, width // 2))
        img[r, a : a + int(rng.integers(width // 2, width + 1))] = rng.integers(120, 256)
    cfg = model.Config.from_sigma(1.0, taps, threshold=40, min_weight=1, segment_mode=segment)
    rows, _, _ = model._lit_rows_weights(model.intensity(rgb(img), cfg.channel_weights), cfg)
    assert np.any(np.diff(rows) > 1)
    assert model.process(rgb(img), cfg) == model.process_reference(rgb(img), cfg)


@settings(max_examples=100, deadline=None)
@given(
    height=st.integers(40, 90), width=st.integers(8, 40), taps=st.sampled_from([3, 5, 7]),
    seed=st.integers(0, 2**32 - 1), segment=st.sampled_from(list(spec.SegmentMode)),
)
def test_candidate_segments_bound_the_vertical_pass(height: int, width: int, taps: int, seed: int,
                                                    segment: spec.SegmentMode) -> None:
    """Strokes far apart over texture with single bright pixels, only in the red channel (the frame read in
    place) or in all three: the row bound's segments hold every row whose vertical pass passes the threshold,
    and the positions stay the plain transcription's."""
    rng = np.random.default_rng(seed)
    frame = np.zeros((height, width, 3), dtype=np.uint8)
    red = rng.integers(0, 30, (height, width)).astype(np.uint8)
    red[rng.random((height, width)) < 0.005] = 200  # bright alone: too little for a blurred row to pass
    for r in (int(rng.integers(taps, height // 3)), int(rng.integers(2 * height // 3, height - taps))):
        red[r : r + int(rng.integers(1, 4))] = rng.integers(120, 256)
    frame[:, :, 0] = red
    frame[:, :, 1] = rng.integers(0, 256, (height, width))  # other channels bright: a looser bound, same rows
    cfg = model.Config.from_sigma(1.0, taps, threshold=60, min_weight=1, segment_mode=segment)
    k, s, t = cfg.kernel, cfg.shift, cfg.threshold
    for img in (frame, rgb(red)):
        candidate, segments = model._candidate_segments(img.reshape(height, -1), k, s, t)
        v = model.blur_vertical(red, k, s)
        passing = np.flatnonzero(v.max(axis=1) > t)
        assert candidate[passing].all()
        inside = np.zeros(height, dtype=bool)
        for a, b in segments:
            inside[a:b] = True
        assert all(inside[max(r - taps // 2, 0) : r + taps // 2 + 1].all() for r in np.flatnonzero(candidate))
        assert model.process(img, cfg) == model.process_reference(img, cfg)


def _plain_best_run(line: list[int], positions: list[int]) -> tuple[int, int]:
    """The spec's strongest run of one line: a running run, replaced as best only by a strictly larger S0."""
    best = cur = (0, 0)
    for x, p in zip(line, positions):
        cur = (cur[0] + x, cur[1] + x * p) if x > 0 else (0, 0)
        if cur[0] > best[0]:
            best = cur
    return best


@settings(max_examples=300, deadline=None)
@given(h=st.integers(1, 12), w=st.integers(1, 12), seed=st.integers(0, 2**32 - 1),
       density=st.floats(0.0, 1.0), top=st.sampled_from([1, 2, 255]))
def test_strongest_segment_sums_is_the_plain_rule(h: int, w: int, seed: int, density: float, top: int) -> None:
    """Every line of random weights, both axes: empty lines (S1 0 too), lit lines end to end, and ties (weights
    from 1..2 make equal runs common: the first one wins)."""
    rng = np.random.default_rng(seed)
    m = (rng.integers(1, top + 1, (h, w)) * (rng.random((h, w)) < density)).astype(np.uint8)
    for axis in (0, 1):
        s0, s1 = model.strongest_segment_sums(m, axis)
        lines = m.T if axis == 0 else m
        exp = [_plain_best_run(line, list(range(len(line)))) for line in lines.tolist()]
        assert list(zip(s0.tolist(), s1.tolist())) == exp


@settings(max_examples=300, deadline=None)
@given(nx=st.integers(1, 14), height=st.integers(1, 20), x0=st.integers(0, 6), seed=st.integers(0, 2**32 - 1),
       density=st.floats(0.0, 1.0), top=st.sampled_from([1, 2, 255]))
def test_strongest_window_sums_over_row_groups(nx: int, height: int, x0: int, seed: int, density: float,
                                               top: int) -> None:
    """The one-buffer pass over a window's weights and their transpose against the plain rule on the frame they
    stand for: rows held in groups with frame rows missing between them (the last row of each group but the
    last one dark, as the weights come), ties, lines lit up to both window edges, a last group lit to its end."""
    rng = np.random.default_rng(seed)
    wrows = np.flatnonzero(rng.random(height) < 0.7).astype(np.int32)
    w = (rng.integers(1, top + 1, (nx, len(wrows))) * (rng.random((nx, len(wrows))) < density)).astype(np.uint8)
    gap_before = np.flatnonzero(np.diff(wrows) != 1)  # each group's last row but the last group's
    w[:, gap_before] = 0
    s0, s1 = model._strongest_window_sums(w, wrows, x0)
    frame = np.zeros((height, nx), dtype=np.int64)  # the window's pixels at their frame rows
    frame[wrows] = w.T
    cols = [_plain_best_run(frame[:, c].tolist(), list(range(height))) for c in range(nx)]
    rows = [_plain_best_run(frame[r].tolist(), list(range(x0, x0 + nx))) for r in wrows.tolist()]
    assert list(zip(s0.tolist(), s1.tolist())) == cols + rows


@settings(max_examples=150, deadline=None)
@given(frame=sparse_frames(), other=sparse_frames(), sigma=st.floats(0.3, 3), taps=st.sampled_from([3, 5, 7, 9]),
       threshold=st.integers(0, 120), channel=st.integers(0, 3), segment=st.sampled_from(list(spec.SegmentMode)))
def test_band_from_the_frame_channel_equals_plain_spec(frame: np.ndarray, other: np.ndarray, sigma: float,
                                                       taps: int, threshold: int, channel: int,
                                                       segment: spec.SegmentMode) -> None:
    """A single-channel intensity takes its band straight from the frame, found from any byte above the
    threshold: the other channels carry strokes of their own (rows the band takes in needlessly, never loses)."""
    h, w = min(len(frame), len(other)), min(frame.shape[1], other.shape[1])
    f = other[:h, :w].copy()
    weights = [0, 0, 0]
    if channel < 3:
        f[:, :, channel] = frame[:h, :w, 0]
        weights[channel] = 1 << spec.INTENSITY_SHIFT
    else:
        weights = list(spec.LUMA_CHANNEL_WEIGHTS)
    cfg = model.Config.from_sigma(sigma, taps, threshold=threshold, min_weight=1, segment_mode=segment,
                                  channel_weights=tuple(weights))
    assert model.process(f, cfg) == model.process_reference(f, cfg)


@pytest.mark.parametrize("shape", [(1, 1), (1, 5), (5, 1), (2, 2), (3, 3), (4, 7), (7, 4), (8, 1), (1, 8)])
@pytest.mark.parametrize("segment", list(spec.SegmentMode))
@pytest.mark.parametrize("weight_mode", list(spec.WeightMode))
def test_tiny_frames(shape: tuple, segment: spec.SegmentMode, weight_mode: spec.WeightMode) -> None:
    rng = np.random.default_rng(sum(shape))
    frame = rng.integers(0, 256, shape + (3,), dtype=np.uint8)
    for cfg in (
        model.Config(kernel=(1, 2, 1), shift=2, threshold=0, min_weight=0, segment_mode=segment,
                     weight_mode=weight_mode),
        model.Config.from_sigma(1.0, 3, threshold=30, min_weight=1, segment_mode=segment, weight_mode=weight_mode),
    ):
        out = model.process(frame, cfg)
        assert out == model.process_reference(frame, cfg)
        assert out.columns.shape == (shape[1],) and out.rows.shape == (shape[0],)


@pytest.mark.parametrize("shape", [(480, 6), (6, 640), (480, 9)])
@pytest.mark.parametrize("segment", list(spec.SegmentMode))
def test_float32_fallback_on_bright_frames(shape: tuple, segment: spec.SegmentMode) -> None:
    """Bright everywhere: column S1 (480 rows) or row S1 (640 columns) passes 2**24, so float64 takes over."""
    frame = np.full(shape + (3,), 255, dtype=np.uint8)
    frame[::5] = 200  # some structure, still lit everywhere at threshold 0
    cfg = model.Config.from_sigma(1.5, 3, threshold=0, min_weight=0, segment_mode=segment)
    s0 = shape[0] * 255
    assert s0 * (shape[0] - 1) >= 1 << 24 or shape[1] * 255 * (shape[1] - 1) >= 1 << 24
    assert model.process(frame, cfg) == model.process_reference(frame, cfg)


def test_slow_pass_kernel_and_heavy_kernel_equal_plain_spec() -> None:
    """Kernels outside the fast path: one whose partial sums leave float32 and one summing past 2**shift."""
    rng = np.random.default_rng(3)
    img = rng.integers(0, 60, (40, 50)).astype(np.uint8)
    img[20, 5:45] = 250
    img[31:33, 10:12] = 180
    for kernel, shift in (((4095, 4095, 4095), 12), ((300, 600, 300), 10)):
        for segment in spec.SegmentMode:
            cfg = model.Config(kernel=kernel, shift=shift, threshold=70, min_weight=1, segment_mode=segment)
            assert model.process(rgb(img), cfg) == model.process_reference(rgb(img), cfg)


@pytest.mark.slow
@pytest.mark.parametrize("segment", list(spec.SegmentMode))
def test_full_frames_equal_plain_spec(segment: spec.SegmentMode) -> None:
    """640x480: the demo scene (line, reflection, texture) and a vertical line, the default kernel."""
    from plazer import scene

    demo = scene.render_demo(seed=7).frame
    vertical = np.zeros((480, 640), dtype=np.uint8)
    vertical[:, 300:303] = 230
    vertical[100:140, 500] = 120  # a weaker second segment in some rows
    cfg = model.Config.from_sigma(spec.DEFAULT_SIGMA, spec.DEFAULT_TAPS, segment_mode=segment)
    for frame in (demo, rgb(vertical)):
        assert model.process(frame, cfg) == model.process_reference(frame, cfg)
