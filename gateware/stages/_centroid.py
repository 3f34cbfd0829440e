"""The centroid stage both axes share: the token's coordinates in the axis' terms, the ``w * index`` products,
run tracking, the final sums and the frame-end tail.  Only where a line's running sums live differs (block
RAM for the columns, registers for the row being streamed): :meth:`Centroid.accumulate`."""

from __future__ import annotations

from collections.abc import Callable

from amaranth.hdl import Module, Mux, ShapeLike, Signal, Value
from amaranth.lib import data, stream
from amaranth.lib.wiring import In, Out

from plazer import spec

from ..layouts import Axis, TokenLayout, height_bits, width_bits
from ._common import Latch, adder_tree, delay_line, fanout, lut_product_terms
from .divider import DivisionLayout, den_bits, num_bits
from .stage import Stage


def sample_layout(index_bits: int, line_bits: int, tag_shape: ShapeLike) -> data.StructLayout:
    """One weighted pixel as a centroid stage sees it, in its own axis' terms (made from the token on entry).

    ``line`` is the accumulator (column for the column stage, row for the row stage) and the result's index;
    ``index`` the coordinate along the line that S1 weighs with.  ``interior`` is set when the pixel lies
    inside the blurred (valid-only) region, ``reset`` on the line's first interior pixel, ``final`` when the
    line's result is due now (its last token), ``eof`` on the frame's last token.
    """
    return data.StructLayout(
        {
            "weight": spec.INTENSITY_BITS,
            "index": index_bits,
            "line": line_bits,
            "interior": 1,
            "reset": 1,
            "final": 1,
            "eof": 1,
            "first": 1,
            "tag": tag_shape,
        }
    )


def centroid_config_layout(geometry: spec.Geometry, max_lines: int, max_length: int) -> data.StructLayout:
    """``lines``: results per frame on this axis; ``all_lit``: every weight is 1 (binary mode with threshold
    0, where even the border band counts), so a line's position is the middle of the window's extent
    ``lo..hi-1`` along it: ``centre2 = lo + hi - 1`` is twice that, ``span = hi - lo`` the pixels that weigh.
    Both are worked out from the window where the config is latched, so no adder sits on the result path."""
    return data.StructLayout(
        {
            "segment_mode": 1,
            "min_weight": geometry.min_weight_bits,
            "all_lit": 1,
            "lines": width_bits(max_lines),
            "span": width_bits(max_length),
            "centre2": width_bits(2 * max_length),
        }
    )


def state_layout(s0_bits: int, s1_bits: int) -> data.StructLayout:
    """Running run (cur) and the best run so far (best) of one line; best lags cur by one sample."""
    return data.StructLayout({"cur_s0": s0_bits, "cur_s1": s1_bits, "best_s0": s0_bits, "best_s1": s1_bits})


def restart_flag(m: Module, sample: data.View, strongest: Value, name: str) -> Signal:
    """Registered "this sample ends the run" (strongest-segment mode and a zero weight) for the sample one
    level after ``sample``: the flag selects every state bit, so it comes from a flip-flop rather than from
    a zero test of the weight in the clock that uses it."""
    flag = Signal(name=f"{name}_restart")
    m.d.sync += flag.eq(strongest & (sample.weight == 0))
    return flag


def update(old: Value, w: Value, wi: Value, restart: Value, reset: Value, take: Value | None = None) -> dict:
    """Next state for one interior sample.

    ``best`` takes ``cur`` as it was before this sample when that was strictly larger, so the add and the
    compare sit side by side rather than in series (half the logic depth); :func:`pick` does the last
    compare when the line ends.  ``restart``: the run ends here (:func:`restart_flag`); in ALL mode ``cur``
    never restarts, so it is the whole line's sum.  ``take`` is ``old.cur_s0 > old.best_s0`` when the caller
    has it from a register already.
    """
    take = old.cur_s0 > old.best_s0 if take is None else take
    return {
        "cur_s0": Mux(reset, Mux(restart, 0, w), Mux(restart, 0, old.cur_s0 + w)),
        "cur_s1": Mux(reset, Mux(restart, 0, wi), Mux(restart, 0, old.cur_s1 + wi)),
        "best_s0": Mux(reset, 0, Mux(take, old.cur_s0, old.best_s0)),
        "best_s1": Mux(reset, 0, Mux(take, old.cur_s1, old.best_s1)),
    }


def pick(state: Value) -> tuple[Value, Value]:
    """The line's (S0, S1): the best run, or the current one when it grew larger."""
    take = state.cur_s0 > state.best_s0
    return Mux(take, state.cur_s0, state.best_s0), Mux(take, state.cur_s1, state.best_s1)


def pick_registered(m: Module, state: Value, interior: Value, floor: Value,
                    name: str, take_now: Value | None = None) -> tuple[Signal, Signal, Signal]:
    """:func:`pick` over two register stages (compare, then select), zero when not ``interior``.

    Returns (S0, S1, light) registers valid two clocks after ``state``; ``light`` says S0 is below
    ``floor`` = ``max(1, min_weight)`` (no return).  The 18-bit compare and the 44-bit select with its fanout
    do not fit one 150 MHz cycle together, nor does a minimum-weight compare behind the select: both runs are
    compared with ``floor`` beside ``take`` and the select picks the answer.  ``take_now``: the compare
    ``cur_s0 > best_s0`` of ``state`` when the caller keeps it already (the row stage's gap sign).
    """
    take = Signal(name=f"{name}_take")
    snap = Signal(state.shape(), name=f"{name}_snap")
    keep = Signal(name=f"{name}_keep")
    cur_light = Signal(name=f"{name}_cur_light")
    best_light = Signal(name=f"{name}_best_light")
    m.d.sync += [
        take.eq(state.cur_s0 > state.best_s0 if take_now is None else take_now),
        snap.eq(state),
        keep.eq(interior),
        cur_light.eq(state.cur_s0 < floor),
        best_light.eq(state.best_s0 < floor),
    ]
    s0 = Signal(len(state.cur_s0), name=f"{name}_f_s0")
    s1 = Signal(len(state.cur_s1), name=f"{name}_f_s1")
    light = Signal(name=f"{name}_f_light")
    m.d.sync += [
        s0.eq(Mux(take, snap.cur_s0, snap.best_s0) & keep.replicate(len(s0))),
        s1.eq(Mux(take, snap.cur_s1, snap.best_s1) & keep.replicate(len(s1))),
        light.eq(Mux(take, cur_light, best_light) | ~keep),
    ]
    return s0, s1, light


def final_layout(geometry: spec.Geometry) -> data.StructLayout:
    return data.StructLayout({"num": num_bits(geometry), "den": den_bits(geometry), "no_return": 1})


def finals_output(
    m: Module,
    *,
    level_valid: Value,
    s0: Value,
    s1: Value,
    light: Value,
    line: Value,
    eof_valid: Value,
    tag: Value,
    cfg: Value,
    cfg_before: Value,
    taps: int,
    geometry: spec.Geometry,
    out: object,
    name: str,
) -> None:
    """Turn registered final sums into divider inputs and append the tail of border lines after a frame.

    The lines of the last ``taps // 2`` indices lie in the border band and never get a token at the right
    time (for columns, they would arrive after the frame's last pixel), so after the frame's last token this
    emits them itself, one per clock: (0, 0) sums (no return), or the all-lit constant.  ``cfg`` is the
    config copy of this level, ``cfg_before`` the one a level earlier: what the finals need of the config
    beyond its fields (compares, the tail's first line) is worked out from that one into registers, which
    change in the same clock as ``cfg``, so none of that arithmetic sits in a final's path.
    """
    h, frac = taps // 2, geometry.pos_frac_bits
    layout = final_layout(geometry)
    too_small_len = Signal(name=f"{name}_too_small")  # the window's extent weighs less than min_weight
    few = Signal(name=f"{name}_few")  # no more lines than the tail
    tail_first = Signal(geometry.index_bits, name=f"{name}_tail_first")
    any_tail = Signal(name=f"{name}_any_tail")  # the tail has a line at all
    m.d.sync += [
        too_small_len.eq((cfg_before.span < cfg_before.min_weight) | (cfg_before.span == 0)),
        few.eq(cfg_before.lines <= h),
        tail_first.eq(cfg_before.lines - h),
        any_tail.eq(cfg_before.lines != 0),
    ]
    const_num = cfg.centre2 << (frac - 1)  # (lo + hi - 1) / 2 pixels, exact
    tok = Signal(layout, name=f"{name}_tok")
    m.d.comb += [
        tok.num.eq(Mux(cfg.all_lit, const_num, (s1 << frac) + (s0 >> 1))),
        tok.den.eq(Mux(cfg.all_lit, 1, s0)),
        tok.no_return.eq(Mux(cfg.all_lit, too_small_len, light)),
    ]
    # one more register: the sums -> (num, den, no_return) arithmetic gets a clock of its own
    tok_r = Signal(layout, name=f"{name}_tok_r")
    v_r = Signal(name=f"{name}_v_r")
    line_r = Signal.like(line, name=f"{name}_line_r")
    tag_r = Signal.like(tag, name=f"{name}_tag_r")
    m.d.sync += [tok_r.eq(tok), v_r.eq(level_valid), line_r.eq(line), tag_r.eq(tag)]
    tail_hold = Signal(name=f"{name}_tail_hold")  # the frame's last token final is in tok_r this clock
    m.d.sync += tail_hold.eq(eof_valid)
    tail_left = Signal(range(h + 1), name=f"{name}_tail_left")
    tail_line = Signal(geometry.index_bits, name=f"{name}_tail_line")
    tail_tag = Signal(tag.shape(), name=f"{name}_tail_tag")
    tail_val = Signal(layout, name=f"{name}_tail_val")
    o = out

    # The payload is loaded every clock (a line's final, else the tail's next line), so only ``valid``
    # depends on the tail's count: no clock enable over the whole payload behind that decision.  Whether
    # lines are left is a flag kept with the count, not a zero test of it.
    tail_on = Signal(name=f"{name}_tail_on")
    tail_go = tail_on & ~tail_hold & ~v_r
    m.d.sync += [
        o.valid.eq(v_r | tail_go),
        o.payload.num.eq(Mux(v_r, tok_r.num, tail_val.num)),
        o.payload.den.eq(Mux(v_r, tok_r.den, tail_val.den)),
        o.payload.no_return.eq(Mux(v_r, tok_r.no_return, tail_val.no_return)),
        o.payload.index.eq(Mux(v_r, line_r, tail_line)),
        o.payload.tag.eq(Mux(v_r, tag_r, tail_tag)),
    ]
    with m.If(tail_go):
        m.d.sync += [tail_left.eq(tail_left - 1), tail_line.eq(tail_line + 1), tail_on.eq(tail_left != 1)]
    with m.If(eof_valid):
        m.d.sync += [
            tail_left.eq(Mux(few, cfg.lines, h)),
            tail_on.eq(any_tail),
            tail_line.eq(Mux(few, 0, tail_first)),
            tail_tag.eq(tag),
            tail_val.num.eq(Mux(cfg.all_lit, const_num, 0)),
            tail_val.den.eq(Mux(cfg.all_lit, 1, 0)),
            tail_val.no_return.eq(Mux(cfg.all_lit, too_small_len, 1)),
        ]


class Centroid(Stage):
    """Per-line centroid sums over the token stream (counterpart: :func:`plazer.model.centroid_sums` /
    :func:`plazer.model.strongest_segment_sums`); the lines are columns or rows (:attr:`AXIS`).

    Every interior token adds ``(w, w * index)`` to its line's running run (``w * index`` is shift-and-add,
    no DSP); in strongest-segment mode a zero weight ends the run and the best run is kept.  A line's final
    sums leave on its last token; the lines of the border band are emitted by the stage itself after the
    frame's last token (see :func:`finals_output`).  The output is the divider's input stream, one line per
    clock, in line order.  Ports: ``i`` (:class:`~plazer.gateware.layouts.TokenLayout` with 8-bit weights),
    ``o`` (:func:`~plazer.gateware.stages.divider.DivisionLayout`), ``config``
    (:func:`centroid_config_layout`).  Latency: :attr:`STATE_LEVEL` + 4.
    """

    AXIS: int
    PREFIX: str
    #: level at which :meth:`accumulate` has the line's state after the token
    STATE_LEVEL: int

    def __init__(self, taps: int, max_width: int, max_height: int, tag_shape: ShapeLike):
        self.taps, self.max_width, self.max_height = taps, max_width, max_height
        g = self.geometry = spec.Geometry(max_width, max_height)
        column = self.AXIS == Axis.COLUMN
        self.max_lines, max_length = (max_width, max_height) if column else (max_height, max_width)
        index_bits = height_bits(max_height - 1) if column else width_bits(max_width - 1)
        s0_bits, s1_bits = (g.s0_col_bits, g.s1_col_bits) if column else (g.s0_row_bits, g.s1_row_bits)
        self.in_layout = TokenLayout(spec.INTENSITY_BITS, max_width, max_height, tag_shape)
        self.sample = sample_layout(index_bits, g.index_bits, tag_shape)
        self.state = state_layout(s0_bits, s1_bits)
        self.s1_bits = s1_bits
        super().__init__(
            {
                "i": In(stream.Signature(self.in_layout, always_ready=True)),
                "o": Out(stream.Signature(DivisionLayout(g, tag_shape), always_ready=True)),
                "config": In(centroid_config_layout(g, self.max_lines, max_length)),
            },
            self.STATE_LEVEL + 4,
        )

    def accumulate(self, m: Module, sample: list[data.View], valid: list[Value], wi: Value,
                   strongest: Callable[[int], Value]) -> tuple[Value, Value | None]:
        """Update the running state of each interior sample's line with ``(weight, wi)``; return the line's
        state after the sample at level :attr:`STATE_LEVEL`, and ``cur_s0 > best_s0`` of that state if the
        stage keeps it (else None).  ``sample[k]`` / ``valid[k]`` are the sample at level ``k``, ``wi`` its
        ``w * index`` at level 4, ``strongest(k)`` the segment mode at level ``k``."""
        raise NotImplementedError

    def _sample_of(self, m: Module) -> Signal:
        """The entering token in this axis' terms (level 0)."""
        h = self.taps // 2
        t = self.i.payload
        s = Signal(self.sample, name=f"{self.PREFIX}_sample")
        if self.AXIS == Axis.COLUMN:
            line, index, reset, final = t.col, t.row, t.first_row, t.col_final
        else:
            line, index, reset, final = t.row, t.col, t.first_col, t.row_final
        m.d.comb += [
            s.weight.eq(t.value),
            s.index.eq(index - h),
            s.line.eq(line - h),
            s.reset.eq(reset),
            s.final.eq(final),
            s.interior.eq(t.interior),
            s.eof.eq(t.eof),
            s.first.eq(t.first),
            s.tag.eq(t.tag),
        ]
        return s

    def elaborate(self, platform: object) -> Module:
        m = Module()
        name, depth = self.PREFIX, self.STATE_LEVEL + 2
        # its own valid line: the four centroid stages (two per window) see the same tokens, and one merged
        # line's enables reached all four across the chip
        valid = delay_line(m, self.i.valid, depth, f"{name}_valid", own=True)
        tok = delay_line(m, self._sample_of(m), depth, f"{name}_tok")  # tok[k] = the sample at level k
        latch = Latch(m, self.config, valid, [t.first for t in tok], name)
        # The products read their own copies of the level-1 weight and index: the column and row stages take
        # the same tokens, and yosys merges identical flip-flops, so their shared token register would sit
        # between the two stages, a long route from either product.
        (mul_w,) = fanout(m, tok[0].weight, 1, f"{name}_mul_w")
        (mul_i,) = fanout(m, tok[0].index, 1, f"{name}_mul_i")
        wi, tree = adder_tree(m, lut_product_terms(mul_i, mul_w), f"{name}_wi", self.s1_bits)
        assert tree == 3

        def strongest(level: int) -> Value:
            return latch.at(level).segment_mode == spec.SegmentMode.STRONGEST

        state, take = self.accumulate(m, tok, valid, wi, strongest)
        # max(1, min_weight) for the level's pick, registered from the config copy a level earlier (so it
        # changes with the level's own copy): one compare in the pick instead of a compare and a zero test
        mw = latch.at(self.STATE_LEVEL - 1).min_weight
        floor = Signal.like(mw, name=f"{name}_floor")
        m.d.sync += floor.eq(Mux(mw == 0, 1, mw))
        # two more levels: compare, then select (pick_registered)
        f_s0, f_s1, f_light = pick_registered(m, state, tok[self.STATE_LEVEL].interior, floor, name, take)
        t = tok[depth]
        f_valid = Signal(name=f"{name}_f_valid")
        f_eof = Signal(name=f"{name}_f_eof")
        m.d.comb += [f_valid.eq(valid[depth] & t.final), f_eof.eq(valid[depth] & t.eof)]
        finals_output(
            m, level_valid=f_valid, s0=f_s0, s1=f_s1, light=f_light, line=t.line, eof_valid=f_eof, tag=t.tag,
            cfg=latch.at(depth), cfg_before=latch.at(depth - 1), taps=self.taps, geometry=self.geometry,
            out=self.o, name=name,
        )
        return m
