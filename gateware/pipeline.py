"""The laser-line pipeline: RGB888 pixels in, per-window column and row positions out, one pixel per clock.

Stage chain (each a public component in :mod:`plazer.gateware.stages`)::

    Framer -> Intensity -> VerticalBlur -> HorizontalBlur -> Weight -+-> WindowUnit 0 -+-> Readout -> o
                                                                     +-> WindowUnit 1 -+
    WindowUnit = WindowMask -+-> ColumnCentroid -> Divider -+->
                             +-> RowCentroid    -> Divider -+

(with a background store, ``Intensity -> BackgroundStore -> VerticalBlur``.)

Between the framer and the centroid stages every token is a :class:`~plazer.gateware.layouts.TokenLayout`.
Every stage after the framer is a fixed-latency :class:`~plazer.gateware.stages.stage.Stage` that advances
each clock; the pipeline's depth is the sum of their ``latency`` attributes, and the only flow control is at
the two ends: the framer's ``i.ready`` and the read-out's ``o``.  The read-out holds one frame's results and
sends them only once that frame has completed without error, so broken frames emit nothing.

What is fixed at elaboration: ``taps``, the largest frame (``max_width`` x ``max_height``, hence the
position format and every sum's width: :class:`plazer.spec.Geometry`), the number of window units and
whether there is a background store (frames up to 640x480; its mode comes with each frame, not from the
configuration, because it follows the laser, which the camera side knows).
Everything else (frame size, kernel, threshold, modes, the windows' rectangles and axes) is run-time
``config``, latched at each start-of-frame.
"""

from __future__ import annotations

from amaranth.hdl import Module, Signal
from amaranth.lib import stream, wiring
from amaranth.lib.wiring import In, Out

from plazer import spec

from .layouts import ConfigLayout, ErrorLayout, PixelLayout, ResultLayout
from .stages._common import delay
from .stages.background import BackgroundStore
from .stages.framer import Framer
from .stages.hblur import HorizontalBlur
from .stages.intensity import Intensity
from .stages.readout import Readout
from .stages.vblur import VerticalBlur
from .stages.weight import Weight
from .stages.window import WindowUnit

__all__ = ["LaserLinePipeline", "pipeline_timing"]

#: clocks from the framer's token to its first stage (the framer's output register is counted in ``latency``)
_FRAMER_REGISTERS = 3


def pipeline_timing(taps: int) -> dict:
    """Fixed latencies (clocks) of a ``taps`` pipeline (see :attr:`LaserLinePipeline.timing`)."""
    return LaserLinePipeline(taps=taps).timing


class LaserLinePipeline(wiring.Component):
    """The whole streaming pipeline (counterpart: :func:`plazer.model.process_windows`), bit-exact with the
    model.

    Parameters: ``taps`` (odd, 3..15; the device's kernel length: a shorter kernel runs zero-padded),
    ``max_width``, ``max_height`` (largest frame, 1..``spec.MAX_FRAME`` each; run-time ``config.width/height``
    may be anything from 1 up to them), ``windows`` (window units, 1..``spec.MAX_WINDOWS``), ``background``
    (a :class:`~plazer.gateware.stages.background.BackgroundStore` after the intensity stage).
    :attr:`geometry` is the build's :class:`plazer.spec.Geometry`.

    Ports: ``i`` pixels (:data:`~plazer.gateware.layouts.PixelLayout`), ``config``
    (:class:`~plazer.gateware.layouts.ConfigLayout`, latched at each start-of-frame), ``o`` results
    (:class:`~plazer.gateware.layouts.ResultLayout`: per window that is on, its columns then its rows, after
    each good frame), ``busy``, ``errors`` (sticky), ``clear_errors``, ``abort``; with a background store
    also ``background`` (:class:`plazer.spec.BackgroundMode`), taken with each frame's first pixel.  See
    docs/gateware.md for the timing.
    """

    def __init__(self, *, taps: int = spec.MAX_TAPS, max_width: int = spec.DEFAULT_GEOMETRY.max_width,
                 max_height: int = spec.DEFAULT_GEOMETRY.max_height, windows: int = spec.DEFAULT_WINDOWS,
                 background: bool = False):
        if not (isinstance(taps, int) and taps % 2 == 1 and spec.MIN_TAPS <= taps <= spec.MAX_TAPS):
            raise ValueError(f"taps must be odd and in {spec.MIN_TAPS}..{spec.MAX_TAPS}, got {taps!r}")
        if not (isinstance(windows, int) and 1 <= windows <= spec.MAX_WINDOWS):
            raise ValueError(f"windows must be an integer in 1..{spec.MAX_WINDOWS}, got {windows!r}")
        self.geometry = spec.Geometry(max_width, max_height)  # ValueError naming the limit
        self.taps, self.max_width, self.max_height, self.n_windows = taps, max_width, max_height, windows
        size = {"max_width": max_width, "max_height": max_height}
        self.store = BackgroundStore(**size) if background else None  # ValueError past 640x480
        #: the token stream's stages, in order
        self.front = [
            Intensity(**size),
            *([self.store] if self.store else []),
            VerticalBlur(taps, **size),
            HorizontalBlur(taps, **size),
            Weight(**size),
        ]
        self.units = [WindowUnit(taps, max_width, max_height, name=f"win{n}") for n in range(windows)]
        self.readout = Readout(max_width, max_height, windows)
        self.timing = self._timing()
        #: clocks from the framer's token to the window units' inputs
        self.front_latency = self.timing["front"]
        # Every stage has sampled the frame config once the start-of-frame token has entered the last one.
        self.holdoff = self.front_latency + 2
        # A frame's results are all in the read-out's store this long after its last token.
        self.commit_delay = self.timing["commit"]
        #: With no stalls, a frame's last result leaves ``pixels + results + latency`` clocks after its first
        #: pixel is accepted (``results`` = ``width + height`` for the default windows); the tests measure it.
        self.latency = self.timing["latency"]
        self.framer = Framer(taps, max_width, max_height, windows=windows, holdoff=self.holdoff, min_line=8)
        super().__init__(
            {
                **({"background": In(spec.BackgroundMode)} if background else {}),
                "i": In(stream.Signature(PixelLayout)),
                "config": In(ConfigLayout(taps, max_width, max_height, windows)),
                "o": Out(stream.Signature(ResultLayout(max_width, max_height, windows))),
                "busy": Out(1),
                "errors": Out(ErrorLayout),
                "clear_errors": In(1),
                "abort": In(1),
            }
        )

    def _timing(self) -> dict:
        """The stages' latencies summed.

        ``front``: framer token to the window units; ``commit``: a frame's last token until all its results
        are stored (mask, centroid, divider, the ``taps // 2`` border lines the centroid stages emit after
        the frame, the store's write); ``latency``: what a frame takes beyond one clock per pixel and one per
        result, i.e. with no stalls the last result leaves ``pixels + results + latency`` clocks after the
        first pixel is accepted.
        """
        front = sum(stage.latency for stage in self.front)
        commit = front + self.units[0].latency + self.taps // 2 + 2
        return {"front": front, "commit": commit, "latency": _FRAMER_REGISTERS + commit + Readout.START_LATENCY}

    def elaborate(self, platform: object) -> Module:
        m = Module()
        fr, ro = self.framer, self.readout
        it, vb, hb, wt = (stage for stage in self.front if stage is not self.store)
        for name, sub in (("framer", fr), ("intensity", it), ("vblur", vb), ("hblur", hb), ("weight", wt),
                          ("readout", ro), *((unit.name, unit) for unit in self.units)):
            m.submodules[name] = sub

        wiring.connect(m, wiring.flipped(self.i), fr.i)
        m.d.comb += [
            fr.config.eq(self.config),
            fr.abort.eq(self.abort),
            fr.clear_errors.eq(self.clear_errors),
            self.errors.eq(fr.errors),
        ]
        fc = fr.frame_config
        wiring.connect(m, fr.o, it.i)
        if self.store is None:
            wiring.connect(m, it.o, vb.i)
        else:
            m.submodules.background = self.store
            wiring.connect(m, it.o, self.store.i)
            wiring.connect(m, self.store.o, vb.i)
            # Held from the first pixel's accept until the next frame's: long after the store has sampled it.
            mode = Signal(spec.BackgroundMode, name="background_mode")
            with m.If(self.i.valid & self.i.ready & self.i.payload.first):
                m.d.sync += mode.eq(self.background)
            m.d.comb += self.store.config.eq(mode)
        wiring.connect(m, vb.o, hb.i)
        wiring.connect(m, hb.o, wt.i)
        m.d.comb += [
            it.config.eq(fc.weights),
            vb.config.coef.eq(fc.coef),
            vb.config.shift.eq(fc.shift),
            hb.config.coef.eq(fc.coef),
            hb.config.shift.eq(fc.shift),
            wt.config.threshold.eq(fc.threshold),
            wt.config.weight_mode.eq(fc.weight_mode),
        ]
        all_lit = (fc.weight_mode == spec.WeightMode.BINARY) & (fc.threshold == 0)
        for n, unit in enumerate(self.units):
            m.d.comb += [
                unit.i.valid.eq(wt.o.valid),
                unit.i.payload.eq(wt.o.payload),
                unit.config.window.eq(fc.windows[n]),
                unit.config.width.eq(fc.width),
                unit.config.height.eq(fc.height),
                unit.config.segment_mode.eq(fc.segment_mode),
                unit.config.min_weight.eq(fc.min_weight),
                unit.config.all_lit.eq(all_lit),
            ]
            wiring.connect(m, unit.cols, ro.cols[n])
            wiring.connect(m, unit.rows, ro.rows[n])

        # Commit: a fixed delay after the frame's last token every result of that frame is stored.  The frame
        # config still holds the frame's windows then: the framer takes no pixel between the two.
        last_token = fr.o.valid & fr.o.payload.eof
        m.d.comb += [
            ro.commit.eq(delay(m, last_token, self.commit_delay, "commit")),
            ro.windows.eq(fc.windows),
            fr.release.eq(ro.release),
        ]
        wiring.connect(m, ro.o, wiring.flipped(self.o))

        # busy: a frame open, tokens or results in flight, or results waiting to be read out.
        inflight = Signal(range(self.commit_delay + 2))
        with m.If(fr.o.valid):
            m.d.sync += inflight.eq(self.commit_delay + 1)
        with m.Elif(inflight != 0):
            m.d.sync += inflight.eq(inflight - 1)
        m.d.comb += self.busy.eq(fr.open | fr.pending | (inflight != 0) | ro.busy)
        return m
