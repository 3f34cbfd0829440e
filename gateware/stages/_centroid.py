"""What the column and row centroid stages share: run tracking, the final sums and the frame-end tail."""

from __future__ import annotations

from amaranth.hdl import Module, Mux, Signal, Value
from amaranth.lib import data

from plazer import spec

from ..layouts import INDEX_BITS, width_bits
from .divider import DEN_BITS, NUM_BITS


def centroid_in_layout(index_bits: int, tag_shape: object) -> data.StructLayout:
    """Token of one blurred pixel as a centroid stage sees it.

    ``line`` is the accumulator (column for the column stage, row for the row stage) and the result's index;
    ``index`` the coordinate along the line that S1 weighs with.  ``interior`` is set when the pixel lies
    inside the blurred (valid-only) region, ``reset`` on the line's first interior pixel, ``final`` when the
    line's result is due now (its last token), ``eof`` on the frame's last token.
    """
    return data.StructLayout(
        {
            "weight": spec.INTENSITY_BITS,
            "index": index_bits,
            "line": INDEX_BITS,
            "interior": 1,
            "reset": 1,
            "final": 1,
            "eof": 1,
            "first": 1,
            "tag": tag_shape,
        }
    )


def centroid_config_layout(max_lines: int, max_length: int) -> data.StructLayout:
    """``lines``: results per frame on this axis; ``length``: pixels per line; ``all_lit``: every weight is 1
    (binary mode with threshold 0, where even the border band counts), giving position ``(length-1)/2``."""
    return data.StructLayout(
        {
            "segment_mode": 1,
            "min_weight": spec.MIN_WEIGHT_BITS,
            "all_lit": 1,
            "lines": width_bits(max_lines),
            "length": width_bits(max_length),
        }
    )


def state_layout(s0_bits: int, s1_bits: int) -> data.StructLayout:
    """Running run (cur) and the best run so far (best) of one line; best lags cur by one sample."""
    return data.StructLayout({"cur_s0": s0_bits, "cur_s1": s1_bits, "best_s0": s0_bits, "best_s1": s1_bits})


def update(old: Value, w: Value, wi: Value, strongest: Value, reset: Value) -> dict:
    """Next state for one interior sample.

    ``best`` takes ``cur`` as it was before this sample when that was strictly larger, so the add and the
    compare sit side by side rather than in series (half the logic depth); :func:`pick` does the last
    compare when the line ends.  In ALL mode ``cur`` never restarts, so it is the whole line's sum.
    """
    restart = strongest & (w == 0)
    take = old.cur_s0 > old.best_s0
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


def pick_registered(m: Module, state: Value, interior: Value, name: str) -> tuple[Signal, Signal]:
    """:func:`pick` over two register stages (compare, then select), zero when not ``interior``.

    Returns (S0, S1) registers valid two clocks after ``state``: the 18-bit compare and the 44-bit select
    with its fanout do not fit one 150 MHz cycle together.
    """
    take = Signal(name=f"{name}_take")
    snap = Signal(state.shape(), name=f"{name}_snap")
    keep = Signal(name=f"{name}_keep")
    m.d.sync += [take.eq(state.cur_s0 > state.best_s0), snap.eq(state), keep.eq(interior)]
    s0 = Signal(len(state.cur_s0), name=f"{name}_f_s0")
    s1 = Signal(len(state.cur_s1), name=f"{name}_f_s1")
    m.d.sync += [
        s0.eq(Mux(take, snap.cur_s0, snap.best_s0) & keep.replicate(len(s0))),
        s1.eq(Mux(take, snap.cur_s1, snap.best_s1) & keep.replicate(len(s1))),
    ]
    return s0, s1


FinalLayout = data.StructLayout({"num": NUM_BITS, "den": DEN_BITS, "no_return": 1})


def finals_output(
    m: Module,
    *,
    level_valid: Value,
    s0: Value,
    s1: Value,
    line: Value,
    eof_valid: Value,
    tag: Value,
    cfg: Value,
    taps: int,
    out: object,
    name: str,
) -> None:
    """Turn registered final sums into divider inputs and append the tail of border lines after a frame.

    The lines of the last ``taps // 2`` indices lie in the border band and never get a token at the right
    time (for columns, they would arrive after the frame's last pixel), so after the frame's last token this
    emits them itself, one per clock: (0, 0) sums (no return), or the all-lit constant.
    """
    h = taps // 2
    mw = cfg.min_weight
    too_small_len = (cfg.length < mw) | (cfg.length == 0)
    const_num = (cfg.length - 1) << (spec.POS_FRAC_BITS - 1)  # (n-1)/2 pixels in Q10.6, exact
    tok = Signal(FinalLayout, name=f"{name}_tok")
    m.d.comb += [
        tok.num.eq(Mux(cfg.all_lit, const_num, (s1 << spec.POS_FRAC_BITS) + (s0 >> 1))),
        tok.den.eq(Mux(cfg.all_lit, 1, s0)),
        tok.no_return.eq(Mux(cfg.all_lit, too_small_len, (s0 < mw) | (s0 == 0))),
    ]
    # one more register: the sums -> (num, den, no_return) arithmetic gets a clock of its own
    tok_r = Signal(FinalLayout, name=f"{name}_tok_r")
    v_r = Signal(name=f"{name}_v_r")
    line_r = Signal.like(line, name=f"{name}_line_r")
    tag_r = Signal.like(tag, name=f"{name}_tag_r")
    m.d.sync += [tok_r.eq(tok), v_r.eq(level_valid), line_r.eq(line), tag_r.eq(tag)]
    tail_hold = Signal(name=f"{name}_tail_hold")  # the frame's last token final is in tok_r this clock
    m.d.sync += tail_hold.eq(eof_valid)
    tail_left = Signal(range(h + 1), name=f"{name}_tail_left")
    tail_line = Signal(INDEX_BITS, name=f"{name}_tail_line")
    tail_tag = Signal(tag.shape(), name=f"{name}_tail_tag")
    tail_val = Signal(FinalLayout, name=f"{name}_tail_val")
    o = out
    m.d.sync += o.valid.eq(0)
    with m.If(v_r):
        m.d.sync += [
            o.valid.eq(1),
            o.payload.num.eq(tok_r.num),
            o.payload.den.eq(tok_r.den),
            o.payload.no_return.eq(tok_r.no_return),
            o.payload.index.eq(line_r),
            o.payload.tag.eq(tag_r),
        ]
    with m.Elif((tail_left != 0) & ~tail_hold):
        m.d.sync += [
            o.valid.eq(1),
            o.payload.num.eq(tail_val.num),
            o.payload.den.eq(tail_val.den),
            o.payload.no_return.eq(tail_val.no_return),
            o.payload.index.eq(tail_line),
            o.payload.tag.eq(tail_tag),
            tail_left.eq(tail_left - 1),
            tail_line.eq(tail_line + 1),
        ]
    with m.If(eof_valid):
        few = cfg.lines <= h
        m.d.sync += [
            tail_left.eq(Mux(few, cfg.lines, h)),
            tail_line.eq(Mux(few, 0, cfg.lines - h)),
            tail_tag.eq(tag),
            tail_val.num.eq(Mux(cfg.all_lit, const_num, 0)),
            tail_val.den.eq(Mux(cfg.all_lit, 1, 0)),
            tail_val.no_return.eq(Mux(cfg.all_lit, too_small_len, 1)),
        ]
