"""Framer: checks start-of-frame / end-of-line against the configured size, raises sticky errors, resyncs,
and turns accepted pixels into the tokens the rest of the pipeline consumes."""

from __future__ import annotations

from amaranth.hdl import Cat, Const, Module, Mux, Signal, Value
from amaranth.lib import stream, wiring
from amaranth.lib.wiring import In, Out

from plazer import spec

from ..layouts import ConfigLayout, ErrorLayout, PixelLayout, RGBLayout, TokenLayout, height_bits, width_bits
from ._common import at_least_registered, fanout

__all__ = ["Framer"]


class Framer(wiring.Component):
    """Frame checker and token generator: accepted pixels out as :class:`~plazer.gateware.layouts.TokenLayout`
    tokens (RGB888 value), with the marks every later stage needs computed once here.

    Rules (documented in docs/gateware.md): a frame opens on a pixel with ``first``; the framer then expects
    exactly ``height`` lines of ``width`` pixels, each line's last pixel carrying ``last``.  Violations set a
    sticky flag in ``errors``, drop the frame (no ``eof`` token, so no results) and the framer ignores
    pixels until the next ``first``; a ``first`` inside an open frame drops that frame and opens the new one.
    ``abort`` drops the open frame and the pixel offered in its clock, a ``first`` too.  The frame is judged
    on its ``height`` lines: pixels after them without ``first`` raise ``extra_line`` (the frame's results are
    already out) and are dropped.

    Flow control (``i.ready`` low): from a good frame's last pixel until ``release`` says its results have
    left the pipeline's result store (it holds one frame; the double buffer a host reads from is
    :class:`~plazer.gateware.results.ResultsBuffer`, downstream); for a new frame within ``holdoff`` clocks
    of the previous one (only frames smaller than the pipeline depth: the stages latch their config from
    :attr:`frame_config` as the start-of-frame token passes them); and ``min_line - width`` clocks after
    each line of a frame narrower than ``min_line`` (the line buffers and column accumulators need that
    read-modify-write distance).  Inside a frame of ``min_line`` pixels or wider, one pixel per clock with
    no bubbles.

    ``bad_config``: a start-of-frame whose width or height is outside 1..max, or whose windows do not give a
    measurement (none on, or one that is on not inside the frame), drops the frame like any framing error.
    """

    def __init__(
        self,
        taps: int = spec.MAX_TAPS,
        max_width: int = spec.DEFAULT_GEOMETRY.max_width,
        max_height: int = spec.DEFAULT_GEOMETRY.max_height,
        *,
        windows: int = spec.DEFAULT_WINDOWS,
        holdoff: int = 64,
        min_line: int = 8,
    ):
        spec.Geometry(max_width, max_height)  # refuses a size no build can have
        self.taps, self.max_width, self.max_height, self.n_windows = taps, max_width, max_height, windows
        self.holdoff, self.min_line = holdoff, min_line
        self.tok_layout = TokenLayout(RGBLayout, max_width, max_height)
        self.config_layout = ConfigLayout(taps, max_width, max_height, windows)
        super().__init__(
            {
                "i": In(stream.Signature(PixelLayout)),
                "config": In(self.config_layout),
                "o": Out(stream.Signature(self.tok_layout, always_ready=True)),
                "frame_config": Out(self.config_layout),
                "errors": Out(ErrorLayout),
                "clear_errors": In(1),
                "abort": In(1),
                "release": In(1),  # the stored frame's results have been read out
                "open": Out(1),
                "pending": Out(1),  # a good frame's results are not yet fully read out
            }
        )

    def elaborate(self, platform: object) -> Module:
        m = Module()
        h = self.taps // 2
        px = self.i.payload
        cfg = self.frame_config
        # The config port is registered twice before use (and its validity check once), so no path runs from
        # the config registers of the host through the checks into 174 latch enables: the frame uses the
        # config as it was two clocks before its start-of-frame pixel is accepted.
        layout = self.config_layout
        cin1 = Signal(layout)
        cin = Signal(layout)
        cin_next = Signal(layout)  # cin two clocks later: what frame_config loads, two clocks after the accept
        cin_next1 = Signal(layout)
        bad_cfg = Signal()
        win_bad = self._window_checks(m)  # for cin1
        any_on = Signal()
        m.d.comb += any_on.eq(Cat(cin1.windows[n].axis != spec.WindowAxis.OFF for n in range(self.n_windows)).any())
        win_on = Cat(cin1.windows[n].axis != spec.WindowAxis.OFF for n in range(self.n_windows))
        m.d.sync += [
            cin1.eq(self.config),
            cin.eq(cin1),
            cin_next1.eq(cin),
            cin_next.eq(cin_next1),
            bad_cfg.eq((cin1.width == 0) | (cin1.width > self.max_width)
                       | (cin1.height == 0) | (cin1.height > self.max_height) | ~any_on
                       | Cat(win_on[n] & win_bad[n].any() for n in range(self.n_windows)).any()),
        ]
        # What the start-of-frame pixel's decisions need of the size, worked out from cin1 in step with cin,
        # so those decisions read flip-flops rather than compares and subtractors of the config
        w_is1, w_is2, h_is1, h_is2, narrow_c = (Signal(name=f"cin_{n}") for n in ("w1", "w2", "h1", "h2", "narrow"))
        wm1_c, wm2_c = Signal.like(cin.width, name="cin_wm1"), Signal.like(cin.width, name="cin_wm2")
        hm2_c = Signal.like(cin.height, name="cin_hm2")
        m.d.sync += [
            w_is1.eq(cin1.width == 1), w_is2.eq(cin1.width == 2),
            h_is1.eq(cin1.height == 1), h_is2.eq(cin1.height == 2),
            narrow_c.eq(cin1.width < self.min_line),
            wm1_c.eq(cin1.width - 1), wm2_c.eq(cin1.width - 2), hm2_c.eq(cin1.height - 2),
        ]
        # The sticky flags are set a clock after the pixel that broke a rule, from a register of that clock's
        # events: the flags are read by the register bank across the chip, and with the accept decision
        # behind them they pulled that decision's logic away from the framer (an error caught in the clock
        # of a clear is kept).
        err = Signal(ErrorLayout)
        new_err = Signal(ErrorLayout)
        caught = Signal(ErrorLayout)
        m.d.comb += self.errors.eq(err)
        m.d.sync += caught.eq(new_err)
        with m.If(self.clear_errors):
            m.d.sync += err.eq(caught)
        with m.Else():
            m.d.sync += err.eq(err.as_value() | caught.as_value())

        # after_frame: the last frame completed (a non-first pixel now means extra lines);
        # idle: nothing seen since reset/clear (a non-first pixel means a missing start-of-frame).
        open_ = Signal()
        after_frame = Signal()
        idle = Signal(init=1)
        row = Signal(height_bits(self.max_height))
        col = Signal(width_bits(self.max_width))
        store_free = Signal(init=1)  # the result store can take the next frame
        since_sof = Signal(range(self.holdoff + 1), init=self.holdoff)
        stall = Signal(range(self.min_line + 1))
        m.d.comb += [self.open.eq(open_), self.pending.eq(~store_free)]

        # `holding` / `stalling` are registered flags (not counter compares) to keep `i.ready` shallow.
        holding = Signal()
        stalling = Signal()
        with m.If(since_sof != self.holdoff):
            m.d.sync += since_sof.eq(since_sof + 1)
        m.d.sync += holding.eq((since_sof != self.holdoff) & (since_sof != self.holdoff - 1))
        with m.If(stall != 0):
            m.d.sync += stall.eq(stall - 1)
        m.d.sync += stalling.eq((stall != 0) & (stall != 1))

        # A pixel offered in the clock of an abort is taken and dropped, a start-of-frame too: it belongs to
        # the frame being dropped (in the SoC, it sat in the framing's skid buffer when ABORT came), and a new
        # frame opened by it would never complete.  So only ``open_`` says whether a new frame may be held
        # off, and the abort stays out of ``i.ready``.
        m.d.comb += self.i.ready.eq(store_free & ~stalling & ~(~open_ & holding))
        accept = self.i.valid & self.i.ready & ~self.abort

        # Where this pixel sits: a start-of-frame is (0, 0) and is checked against the new config.
        cur_row = Mux(px.first, 0, row)
        cur_col = Mux(px.first, 0, col)
        # The marks' compares of row and column with h, 2h and 2h + 1 come from thermometer codes kept with
        # the counters (bit t - 1: the counter is at least t), so no compare sits behind the start-of-frame
        # select on the way into the token.
        row_th = Signal(2 * h + 1, name="row_th")
        col_th = Signal(2 * h + 1, name="col_th")
        cur_row_th = Mux(px.first, 0, row_th)
        cur_col_th = Mux(px.first, 0, col_th)

        def at_least(th: Value, t: int) -> Value:
            return th[t - 1]
        # width-1 / height-1 are latched with the frame (wm1, hm1): equality with a register, no subtractor
        # Registered "this pixel ends its line / is in the last row" flags, updated as the counters move
        # (compares against width-2 / height-2 of the frame), so the per-pixel decision is one mux deep.
        wm1 = Signal.like(cfg.width)
        wm2 = Signal.like(cfg.width)
        hm2 = Signal.like(cfg.height)
        at_eol = Signal()
        at_last_row = Signal()
        end_of_line = Mux(px.first, w_is1, at_eol)
        last_row = Mux(px.first, h_is1, at_last_row)
        in_frame = Mux(px.first, ~bad_cfg, open_)
        line_ok = px.last == end_of_line

        # frame_config loads two clocks after the accept, from registered enables: one per config field, as a
        # single enable of every config bit (several hundred with the windows) is the longest net of the build
        # (and at most 16 bits each: a window's enable alone reached flip-flops all over the chip).  The
        # copies load from a flip-flop, not from the accept decision: that decision's route to copies spread
        # over the chip was the longest path once the rest was registered.  That flip-flop is one copy per
        # group of 8 neighbouring parts: from a single one, its route to copies all over the chip was the
        # longest path.
        load_cfg = Signal()
        fields = [name for name in layout.members if name != "windows"]
        parts = []
        for dst, src in [(cfg[f], cin_next[f]) for f in fields] + [
                (cfg.windows[n], cin_next.windows[n]) for n in range(self.n_windows)]:
            dst, src = Value.cast(dst), Value.cast(src)
            parts += [(dst[i : i + 16], src[i : i + 16]) for i in range(0, len(dst), 16)]
        groups = [parts[i : i + 8] for i in range(0, len(parts), 8)]
        for g, (load_cfg_r, group) in enumerate(zip(fanout(m, load_cfg, len(groups), "load_cfg_r"), groups)):
            for enable, (dst, src) in zip(fanout(m, load_cfg_r, len(group), f"load_cfg_g{g}_"), group):
                with m.If(enable):
                    m.d.sync += dst.eq(src)
        # ... so the token waits two clocks too: stages see the new frame_config when its first token arrives
        tok = Signal(self.tok_layout)
        tok_valid = Signal()
        tok2 = Signal(self.tok_layout)
        tok2_valid = Signal()
        m.d.sync += [tok2_valid.eq(tok_valid), tok2.eq(tok), self.o.valid.eq(tok2_valid), self.o.payload.eq(tok2)]
        emit = Signal()
        eof = Signal()
        m.d.comb += [emit.eq(accept & in_frame & line_ok), eof.eq(emit & end_of_line & last_row)]
        narrow = Signal()  # frame narrower than min_line: the stall after each line, latched with the frame
        stall_len = Signal.like(stall)
        stall_c = Signal.like(stall, name="cin_stall")
        m.d.sync += stall_c.eq(self.min_line - cin1.width)
        with m.If(accept & px.first):
            m.d.sync += [narrow.eq(narrow_c), stall_len.eq(stall_c)]
        m.d.sync += [
            tok_valid.eq(emit),
            tok.value.r.eq(px.r),
            tok.value.g.eq(px.g),
            tok.value.b.eq(px.b),
            tok.first.eq(px.first),
            tok.col.eq(cur_col),
            tok.row.eq(cur_row),
            tok.interior.eq(at_least(cur_row_th, 2 * h) & at_least(cur_col_th, 2 * h)),
            tok.first_row.eq(at_least(cur_row_th, 2 * h) & ~at_least(cur_row_th, 2 * h + 1)),
            tok.first_col.eq(at_least(cur_col_th, 2 * h) & ~at_least(cur_col_th, 2 * h + 1)),
            tok.col_final.eq(last_row & at_least(cur_col_th, h)),
            tok.row_final.eq(end_of_line & at_least(cur_row_th, h)),
            tok.eof.eq(eof),
        ]

        with m.If(self.abort):
            m.d.sync += open_.eq(0)
        with m.If(accept):
            m.d.sync += [idle.eq(0), after_frame.eq(0)]
            with m.If(px.first):
                # the size differences load with any start-of-frame: a frame with a bad config is dropped,
                # so they only matter for good ones, and the config check stays out of their enable
                m.d.sync += [since_sof.eq(0), wm1.eq(wm1_c), wm2.eq(wm2_c), hm2.eq(hm2_c)]
                m.d.comb += new_err.sof_mid_frame.eq(open_)
                with m.If(bad_cfg):
                    m.d.comb += new_err.bad_config.eq(1)
                    m.d.sync += open_.eq(0)
                with m.Else():
                    m.d.comb += load_cfg.eq(1)
                    m.d.sync += open_.eq(1)
            with m.Elif(~in_frame):
                m.d.comb += [new_err.extra_line.eq(after_frame), new_err.no_sof.eq(idle)]
            with m.If(in_frame):
                # The counters move with every pixel of the frame, whether or not its line checks out: a bad
                # line drops the frame, and the next one starts from its start-of-frame pixel, so the line
                # check stays out of the counters' enables.
                with m.If(end_of_line):
                    m.d.sync += [
                        col.eq(0),
                        row.eq(cur_row + 1),
                        col_th.eq(0),
                        row_th.eq(Cat(Const(1, 1), cur_row_th[:-1])),
                        at_eol.eq(Mux(px.first, w_is1, wm1 == 0)),
                        at_last_row.eq(Mux(px.first, h_is2, row == hm2)),
                    ]
                with m.Else():
                    m.d.sync += [
                        col.eq(cur_col + 1),
                        row.eq(cur_row),
                        col_th.eq(Cat(Const(1, 1), cur_col_th[:-1])),
                        row_th.eq(cur_row_th),
                        at_eol.eq(Mux(px.first, w_is2, col == wm2)),
                        at_last_row.eq(Mux(px.first, h_is1, at_last_row)),
                    ]
                with m.If(~line_ok):
                    m.d.comb += [new_err.short_line.eq(px.last), new_err.long_line.eq(~px.last)]
                    m.d.sync += open_.eq(0)
                with m.Elif(end_of_line):
                    with m.If(narrow):
                        m.d.sync += stall.eq(stall_len)
                    with m.If(last_row):
                        m.d.sync += [open_.eq(0), after_frame.eq(1)]

        # One frame's results are stored at a time: a good frame holds the store until it is read out.
        with m.If(eof):
            m.d.sync += store_free.eq(0)
        with m.Elif(self.release):
            m.d.sync += store_free.eq(1)
        with m.If(self.clear_errors):
            m.d.sync += idle.eq(~open_)
        return m

    def _window_checks(self, m: Module) -> list[Signal]:
        """Per window, registered from the config port (so in step with ``cin1``): the four ways it can fail to
        be a non-empty rectangle inside the frame, each compare split in halves whose compares are the
        flip-flops (:func:`~plazer.gateware.stages._common.at_least_registered`: four compares and their OR
        do not fit one 150 MHz clock); whether the window is on is applied with them.  The x0/y0 >= 0 half of the
        rule holds by the fields being unsigned."""
        cfg = self.config
        bad = []
        for n in range(self.n_windows):
            w = cfg.windows[n]
            checks = ((w.x0, w.x1, False), (cfg.width, w.x1, True), (w.y0, w.y1, False), (cfg.height, w.y1, True))
            bad.append(Cat((~ge if below else ge)
                           for ge, below in ((at_least_registered(m, a, b, f"win{n}_fails{k}"), below)
                                             for k, (a, b, below) in enumerate(checks))))
        return bad
