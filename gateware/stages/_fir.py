"""The symmetric FIR datapath both blur passes share: pre-add mirror taps, one DSP multiply per distance,
registered adder tree, round-half-up normalisation shift and clamp (``docs/fixed-point.md`` step 2)."""

from __future__ import annotations

from amaranth.hdl import Cat, Const, Module, Mux, Signal, Value

from plazer import spec

from ..dsp import registered_multiply
from ._common import Latch, adder_tree

ACC_BITS = 25  # 15 taps x 4095 x 255 < 2**24, plus the rounding constant


def fir_latency(taps: int) -> int:
    """Clocks from the window being valid (level ``b``) to the normalised output register."""
    tree = max(1, (taps // 2).bit_length())  # ceil(log2(taps // 2 + 1)) terms; one register even for 1 term
    return 1 + 1 + 1 + tree + 1 + 1 + 1 + 1


def symmetric_fir(
    m: Module, window: list[Value], base: int, latch: Latch, name: str, platform: object = None
) -> Signal:
    """Build the FIR on a ``taps`` long window that is valid at pipeline level ``base``.

    ``latch`` gives the per-level copies of the stage config (``coef`` array, ``shift``).  Returns the
    8-bit output register, valid at level ``base + fir_latency(taps)``.
    """
    taps = len(window)
    h = taps // 2
    # Level base: pre-add the mirror taps (9 bits, registered at base+1 in fabric: an adder in front of the
    # DSP's input register and the route into the DSP column do not fit one clock), so h+1 multipliers do
    # the work of taps; the sums and the coefficients go into the multiplier's input registers (base+2),
    # the product leaves its output register (base+3): one MULT18X18D per distance, both its registers used.
    cfg = latch.at(base + 1)
    prods = []
    for d in range(h + 1):
        pre = Signal(spec.PIXEL_BITS + 1, name=f"{name}_pre{d}")
        m.d.sync += pre.eq(window[h] if d == 0 else window[h - d] + window[h + d])
        prods.append(registered_multiply(m, pre, cfg.coef[d], spec.PIXEL_BITS + 1 + spec.COEF_BITS,
                                         f"{name}_mul{d}", platform))
    acc, tree = adder_tree(m, prods, f"{name}_sum", ACC_BITS)
    lvl = base + 3 + tree
    # lvl -> lvl+1: add the rounding constant (1 << shift) >> 1.
    shift = latch.at(lvl).shift
    rounded = Signal(ACC_BITS, name=f"{name}_rnd")
    m.d.sync += rounded.eq(acc + ((1 << shift) >> 1))
    # lvl+1 -> lvl+2 -> lvl+3: the barrel shift in two steps, by the shift's high bits then by its two low
    # bits (one 4-way select per bit each: the whole shift behind the route of its select bits from the
    # config copy did not fit one clock); lvl+3 -> lvl+4: the clamp, kept apart to keep every path short.
    coarse = Signal(ACC_BITS, name=f"{name}_shr_hi")
    m.d.sync += coarse.eq(rounded >> Cat(Const(0, 2), latch.at(lvl + 1).shift[2:]))
    shifted = Signal(ACC_BITS, name=f"{name}_shr")
    m.d.sync += shifted.eq(coarse >> latch.at(lvl + 2).shift[:2])
    out = Signal(spec.PIXEL_BITS, name=f"{name}_out")
    m.d.sync += out.eq(Mux(shifted[spec.PIXEL_BITS :].any(), spec.PIXEL_MAX, shifted[: spec.PIXEL_BITS]))
    assert lvl + 4 == base + fir_latency(taps)
    return out
