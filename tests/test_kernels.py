"""The compiled inner loops of the model's fast path, against NumPy arithmetic written out here."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from plazer import model

_kernels = model._kernels


def test_built() -> None:
    """Every install with a C compiler builds them; without them the model is slower, and this says why."""
    assert _kernels is not None, "plazer._kernels is not built: reinstall with a C compiler (pip install -e .)"


def plain_weights(band: np.ndarray, kernel: tuple, shift: int, threshold: int) -> np.ndarray:
    h = len(kernel) // 2
    out = np.zeros(band.shape, dtype=np.int64)
    b = band.astype(np.int64)
    for x in range(h, band.shape[1] - h):
        acc = sum(k * b[:, x - h + j] for j, k in enumerate(kernel))
        out[:, x] = np.minimum(255, (acc + ((1 << shift) >> 1)) >> shift)
    return np.maximum(out - threshold, 0)


def plain_runs(w: np.ndarray, index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per column of ``w``: the first run of non-zero values with the largest sum, and sum(w * index)."""
    s0, m = np.zeros(w.shape[1], dtype=np.int64), np.zeros(w.shape[1], dtype=np.int64)
    for c in range(w.shape[1]):
        run_s, run_m = 0, 0
        for i in range(w.shape[0] + 1):
            v = int(w[i, c]) if i < w.shape[0] else 0
            if v:
                run_s, run_m = run_s + v, run_m + v * int(index[i])
                continue
            if run_s > s0[c]:
                s0[c], m[c] = run_s, run_m
            run_s = run_m = 0
    return s0, m


@given(rows=st.integers(0, 6), width=st.integers(1, 90), taps=st.sampled_from([1, 3, 7, 15]),
       shift=st.integers(1, 12), threshold=st.integers(0, 255), seed=st.integers(0, 2**32 - 1),
       heavy=st.booleans())
def test_weights_equal_plain_arithmetic(rows: int, width: int, taps: int, shift: int, threshold: int, seed: int,
                                        heavy: bool) -> None:
    """Any taps (also ones summing past 2**shift, where no block may be skipped), any width, strided rows."""
    rng = np.random.default_rng(seed)
    top = (1 << shift) if heavy else max(1, (1 << shift) // taps)
    kernel = tuple(int(k) for k in rng.integers(0, top + 1, taps))
    band = rng.integers(0, 256, (rows, width + 5), dtype=np.uint8)[:, 2 : 2 + width]  # rows apart by their stride
    out = np.full((rows, width), 7, dtype=np.uint8)
    _kernels.weights(band, kernel, shift, threshold, out)
    assert np.array_equal(out, plain_weights(band, kernel, shift, threshold))


@given(steps=st.integers(1, 40), lines=st.integers(1, 70), density=st.floats(0, 1), seed=st.integers(0, 2**32 - 1))
def test_column_runs_equal_plain_rule(steps: int, lines: int, density: float, seed: int) -> None:
    """Ties go to the first run; index values up to 4095 (the largest frame's)."""
    rng = np.random.default_rng(seed)
    w = (rng.integers(1, 4, (steps, lines + 3), dtype=np.uint8) * (rng.random((steps, lines + 3)) < density))
    w = w.astype(np.uint8)[:, 1 : 1 + lines]
    index = np.sort(rng.choice(4096, steps, replace=False)).astype(np.uint32)
    s0, m = np.zeros(lines, dtype=np.uint32), np.zeros(lines, dtype=np.uint32)
    _kernels.column_runs(w, index, s0, m)
    exp_s0, exp_m = plain_runs(w, index)
    assert np.array_equal(s0, exp_s0) and np.array_equal(m, exp_m)


def test_largest_sums_fit() -> None:
    """A 4096-long line of 255s: S0 and M at their largest."""
    w = np.full((4096, 1), 255, dtype=np.uint8)
    s0, m = np.zeros(1, dtype=np.uint32), np.zeros(1, dtype=np.uint32)
    _kernels.column_runs(w, np.arange(4096, dtype=np.uint32), s0, m)
    assert int(s0[0]) == 255 * 4096 and int(m[0]) == 255 * sum(range(4096))


@pytest.mark.parametrize(("call", "message"), [
    (lambda: _kernels.weights(np.zeros((2, 4), np.uint16), (1,), 1, 0, np.zeros((2, 4), np.uint8)), "band"),
    (lambda: _kernels.weights(np.zeros((2, 4), np.uint8), (1,), 1, 0, np.zeros((2, 5), np.uint8)), "shape"),
    (lambda: _kernels.weights(np.zeros((2, 4), np.uint8), (1, 2), 1, 0, np.zeros((2, 4), np.uint8)), "odd"),
    (lambda: _kernels.weights(np.zeros((2, 4), np.uint8), (-1,), 1, 0, np.zeros((2, 4), np.uint8)), "taps"),
    (lambda: _kernels.weights(np.zeros((2, 4), np.uint8)[:, ::2], (1,), 1, 0, np.zeros((2, 2), np.uint8)), "band"),
    (lambda: _kernels.column_runs(np.zeros((2, 4), np.uint8), np.zeros(3, np.uint32), np.zeros(4, np.uint32),
                                  np.zeros(4, np.uint32)), "index"),
    (lambda: _kernels.column_runs(np.zeros((2, 4), np.uint8), np.zeros(2, np.int64), np.zeros(4, np.uint32),
                                  np.zeros(4, np.uint32)), "index"),
    (lambda: _kernels.column_runs(np.zeros((2, 4), np.uint8), np.zeros(2, np.uint32), np.zeros(4, np.float32),
                                  np.zeros(4, np.uint32)), "s0"),
])
def test_bad_arguments_are_value_errors(call: object, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        call()
