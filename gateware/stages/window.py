"""Measurement windows: the weight mask that confines a window to its rectangle, and the window unit (mask,
column and row centroids, their dividers) the pipeline has one of per window."""

from __future__ import annotations

from amaranth.hdl import Cat, Module, Signal, Value
from amaranth.lib import data, stream, wiring
from amaranth.lib.wiring import In, Out

from plazer import spec

from ..layouts import TokenLayout, WindowLayout, width_bits
from ._common import Latch, at_least_registered
from .column_centroid import ColumnCentroid
from .divider import Divider, QuotientLayout
from .row_centroid import RowCentroid
from .stage import TokenStage

__all__ = ["WindowMask", "WindowUnit", "window_unit_config_layout"]


class WindowMask(TokenStage):
    """Weights outside the window's rectangle become 0 (counterpart: the window rule of
    :func:`plazer.model.process_windows`): a token's weight belongs to the blurred pixel
    ``(row - h, col - h)``, which is inside when ``x0 <= col - h < x1`` and ``y0 <= row - h < y1``.

    Masking the weights, rather than the results, is what makes the strongest segment, the minimum weight
    and the sentinel per window: a run cannot continue past the rectangle's edge and light outside it adds
    nothing.  The bounds are shifted by ``h`` when the frame's config is latched, so the per-token work is
    four compares (in halves from level 1 to 2, joined with their AND from 2 to 3).
    ``config``: :class:`~plazer.gateware.layouts.WindowLayout`.
    """

    PREFIX = "wm"

    def __init__(self, taps: int = spec.MAX_TAPS, *, max_width: int = spec.DEFAULT_GEOMETRY.max_width,
                 max_height: int = spec.DEFAULT_GEOMETRY.max_height, name: str = "wm"):
        self.taps, self.PREFIX = taps, name
        super().__init__(spec.INTENSITY_BITS, spec.INTENSITY_BITS, WindowLayout(max_width, max_height), 3,
                         max_width=max_width, max_height=max_height)

    def datapath(self, m: Module, valid: list[Value], marks: list[data.View], config: Latch,
                 platform: object) -> Value:
        h, name = self.taps // 2, self.PREFIX
        wb = width_bits(max(self.max_width, self.max_height) + h)
        bounds = Signal(data.ArrayLayout(wb, 4), name=f"{name}_bounds")  # x0, x1, y0, y1 plus h
        win = self.config
        m.d.comb += [bounds[i].eq(v + h) for i, v in enumerate((win.x0, win.x1, win.y0, win.y1))]
        b = Latch(m, bounds, valid, [mk.first for mk in marks], f"{name}_b").at(1)
        col, row = marks[1].col, marks[1].row
        weight = Signal(spec.INTENSITY_BITS, name=f"{name}_w")
        weight2 = Signal(spec.INTENSITY_BITS, name=f"{name}_w2")
        m.d.sync += [weight.eq(self.i.payload.value), weight2.eq(weight)]
        # Each of the four compares is split at half its width: the halves' compares in a clock of their own
        # (level 2), then each compare from them and their AND with the weight in the next.
        parts = [at_least_registered(m, a, bound, f"{name}_in{k}")
                 for k, (a, bound) in enumerate(((col, b[0]), (col, b[1]), (row, b[2]), (row, b[3])))]
        inside = Cat(parts[0], ~parts[1], parts[2], ~parts[3])  # x0 <= col < x1, y0 <= row < y1
        out = Signal(spec.INTENSITY_BITS, name=f"{name}_out")
        m.d.sync += out.eq(weight2 & inside.all().replicate(spec.INTENSITY_BITS))
        return out


def window_unit_config_layout(max_width: int, max_height: int) -> data.StructLayout:
    """What a window unit needs of the frame's config: its window, the frame size and the centroid modes."""
    g = spec.Geometry(max_width, max_height)
    return data.StructLayout({
        "window": WindowLayout(max_width, max_height),
        "width": width_bits(max_width),
        "height": width_bits(max_height),
        "segment_mode": spec.SegmentMode,
        "min_weight": g.min_weight_bits,
        "all_lit": 1,
    })


class WindowUnit(wiring.Component):
    """One measurement window: :class:`WindowMask`, then a column and a row centroid with a divider each.

    Both axes are always computed (the read-out sends only what the window's axis asks for); every column
    and row of the frame gets a result, those outside the rectangle with no weight.  ``i`` takes the weight
    stage's tokens, ``cols`` / ``rows`` give the positions in line order, ``config``:
    :func:`window_unit_config_layout`.  Resources per unit: the column state block RAM (one word of four
    sums per column), two dividers and about 100 FF of row state.
    """

    def __init__(self, taps: int, max_width: int, max_height: int, name: str = "win"):
        self.taps, self.max_width, self.max_height, self.name = taps, max_width, max_height, name
        self.geometry = g = spec.Geometry(max_width, max_height)
        self.mask = WindowMask(taps, max_width=max_width, max_height=max_height, name=f"{name}_wm")
        self.col_centroid = ColumnCentroid(taps, max_width, max_height)
        self.row_centroid = RowCentroid(taps, max_width, max_height)
        self.col_divider = Divider(g)
        self.row_divider = Divider(g)
        #: clocks from a token at ``i`` to its line's result (when it is the line's last token)
        self.latency = (self.mask.latency + max(self.col_centroid.latency, self.row_centroid.latency)
                        + self.col_divider.latency)
        super().__init__({
            "i": In(stream.Signature(TokenLayout(spec.INTENSITY_BITS, max_width, max_height), always_ready=True)),
            "config": In(window_unit_config_layout(max_width, max_height)),
            "cols": Out(stream.Signature(QuotientLayout(g), always_ready=True)),
            "rows": Out(stream.Signature(QuotientLayout(g), always_ready=True)),
        })

    def elaborate(self, platform: object) -> Module:
        m = Module()
        wm, cc, rc, cd, rd = self.mask, self.col_centroid, self.row_centroid, self.col_divider, self.row_divider
        for part, sub in (("mask", wm), ("col_centroid", cc), ("row_centroid", rc), ("col_divider", cd),
                          ("row_divider", rd)):
            m.submodules[part] = sub
        cfg = self.config
        win = cfg.window
        wiring.connect(m, wiring.flipped(self.i), wm.i)
        m.d.comb += wm.config.eq(win)
        for stage, lines, lo, hi in ((cc, cfg.width, win.y0, win.y1), (rc, cfg.height, win.x0, win.x1)):
            m.d.comb += [
                stage.i.valid.eq(wm.o.valid),
                stage.i.payload.eq(wm.o.payload),
                stage.config.segment_mode.eq(cfg.segment_mode),
                stage.config.min_weight.eq(cfg.min_weight),
                stage.config.all_lit.eq(cfg.all_lit),
                stage.config.lines.eq(lines),
                stage.config.span.eq(hi - lo),
                stage.config.centre2.eq(lo + hi - 1),
            ]
        wiring.connect(m, cc.o, cd.i)
        wiring.connect(m, rc.o, rd.i)
        wiring.connect(m, cd.o, wiring.flipped(self.cols))
        wiring.connect(m, rd.o, wiring.flipped(self.rows))
        return m
