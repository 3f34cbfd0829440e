"""Camera input over the sensor's parallel video port (DVP: PCLK, VSYNC, HREF, 8 data bits).

Two halves joined by an asynchronous FIFO (:class:`~plazer.gateware.stream.AsyncQueue`):

- :class:`DVPCapture` runs in the sensor's PCLK domain and does only what must happen at the sensor's pace:
  register the pins, pair the bytes of each pixel and mark the frame's first pixel (the first after VSYNC)
  and each line's last (the one before HREF falls), and put a marker word into the FIFO where VSYNC rose.
  It needs no configuration, so nothing but the FIFO and one pulse synchroniser (VSYNC, for the frame
  period) crosses the clock boundary.
- :class:`DVPInput` (the component the SoC uses) runs in the pipeline domain: it decodes the format
  (:mod:`plazer.pixelformat`, bit-exact with :func:`plazer.pixelformat.dvp_pixels`), measures the sensor's
  frame (width of its first line, lines, pipeline clocks from VSYNC to VSYNC), flags a frame whose size is
  not the configured one, and decides at each start-of-frame whether the pipeline takes the frame.

Drops: a frame that starts while ``accept`` is low (the pipeline cannot take a frame) is discarded whole
and counted.  When the FIFO is full (the pipeline stalled for longer than the FIFO holds) the capture side
drops the pixel and the rest of the frame, and the next VSYNC marker, which waits for room, reports in
order whether the frame was cut and how many frames were lost before their first pixel; the far side counts
them as dropped and sets the sticky ``overflow`` error.  Capture starts clean after the marker, so nothing
ever locks up.  A frame cut while being forwarded reaches the pipeline short; its framer drops it and flags
the framing error as for any malformed frame.
"""

from __future__ import annotations

from amaranth.hdl import DomainRenamer, Module, Mux, Signal
from amaranth.lib import cdc, data, stream, wiring
from amaranth.lib.wiring import In, Out

from plazer import spec
from plazer.pixelformat import PixelFormat

from .laser import LaserStateLayout
from .layouts import PixelLayout, height_bits, width_bits
from .stream import AsyncQueue, SkidBuffer

__all__ = ["DVPPads", "DVPWordLayout", "DVPErrorLayout", "DVPCapture", "DVPInput"]

#: The sensor's pins, sampled on PCLK's rising edge (where both sensors' data is stable).
DVPPads = wiring.Signature({"vsync": In(1), "href": In(1), "data": In(8)})

#: One pixel's two bytes in arrival order, with its framing.
#: What a VSYNC marker word reports about the frames since the previous marker: ``cut`` the frame lost
#: pixels after its first, ``lost`` frames whose first pixel was lost (never seen by the far side at all).
DVPMarkerLayout = data.StructLayout({"lost": 8, "cut": 1})

#: One FIFO word: a pixel's two bytes in arrival order with its framing and the laser's state while it was
#: exposed, or (``vsync``) a marker of where VSYNC rose, so the far side closes each frame in order with the
#: pixels.
DVPWordLayout = data.StructLayout({
    "bytes": data.UnionLayout({
        "pixel": data.StructLayout({"first_byte": 8, "second_byte": 8}),
        "marker": DVPMarkerLayout,
    }),
    "sof": 1, "eol": 1, "vsync": 1, "laser": LaserStateLayout,
})

#: Sticky errors of the camera input.
DVPErrorLayout = data.StructLayout({"size_mismatch": 1, "overflow": 1})

_DEFAULT = spec.DEFAULT_GEOMETRY
MEASURE_BITS = 16  # measured width/height: saturate at 65535
PERIOD_BITS = 32
COUNT_BITS = 32


class DVPCapture(wiring.Component):
    """PCLK-domain half: pins in, :data:`DVPWordLayout` words out to a FIFO write port.

    ``vsync_rise`` is a one-PCLK pulse for the pipeline-domain side's frame-period counter; ``laser`` (the
    strobe's state, which changes only at VSYNC) goes with every pixel.
    """

    def __init__(self) -> None:
        super().__init__({
            "pads": In(DVPPads), "w_data": Out(DVPWordLayout), "w_en": Out(1), "w_rdy": In(1),
            "vsync_rise": Out(1), "laser": In(LaserStateLayout),
        })

    def elaborate(self, platform: object) -> Module:
        m = Module()
        vsync, href, pins = Signal(), Signal(), Signal(8)
        m.d.sync += [vsync.eq(self.pads.vsync), href.eq(self.pads.href), pins.eq(self.pads.data)]

        vsync_prev = Signal()
        phase = Signal()  # 1: the first byte of a pixel is held
        first_byte = Signal(8)
        held = Signal(DVPWordLayout)  # the newest pixel, written once we know whether it ends its line
        held_valid = Signal()
        sof_pending = Signal()  # VSYNC seen, the frame's first pixel not yet
        m.d.sync += vsync_prev.eq(vsync)
        m.d.comb += self.vsync_rise.eq(vsync & ~vsync_prev)

        write = Signal()  # a pixel is due this cycle: ``held``, ending its line when HREF is low
        pixel = Signal(DVPWordLayout)
        m.d.comb += pixel.eq(held)
        with m.If(href):
            with m.If(~phase):
                m.d.sync += [first_byte.eq(pins), phase.eq(1)]
            with m.Else():
                m.d.comb += write.eq(held_valid)
                m.d.sync += [
                    phase.eq(0), held_valid.eq(1), sof_pending.eq(0), held.sof.eq(sof_pending), held.eol.eq(0),
                    held.bytes.pixel.first_byte.eq(first_byte), held.bytes.pixel.second_byte.eq(pins),
                    held.laser.eq(self.laser),
                ]
        with m.Else():
            m.d.sync += [phase.eq(0), held_valid.eq(0)]  # an odd byte at the end of a line is dropped
            m.d.comb += [write.eq(held_valid), pixel.eol.eq(1)]
        with m.If(vsync):
            m.d.sync += sof_pending.eq(1)

        # Once a pixel is lost, the rest of its frame is dropped too, up to the VSYNC marker, which waits for
        # room and has priority: it tells the far side, in order, what was lost since the last marker.
        discard, cut, lost = Signal(), Signal(), Signal(8)
        marker_pending = Signal()
        marker_go = (marker_pending | self.vsync_rise) & self.w_rdy
        pixel_go = write & ~discard & self.w_rdy & ~marker_go
        with m.If(marker_go):
            m.d.comb += [self.w_data.vsync.eq(1), self.w_data.bytes.marker.cut.eq(cut),
                         self.w_data.bytes.marker.lost.eq(lost), self.w_en.eq(1)]
            m.d.sync += [marker_pending.eq(0), cut.eq(0), lost.eq(0), discard.eq(0)]
        with m.Elif(self.vsync_rise):
            m.d.sync += marker_pending.eq(1)
        with m.Else():
            m.d.comb += [self.w_data.eq(pixel), self.w_en.eq(pixel_go)]
        with m.If(write & ~pixel_go):
            m.d.sync += discard.eq(1)
            with m.If(pixel.sof):  # the frame's first pixel: the far side never sees this frame at all
                m.d.sync += lost.eq(Mux(lost == 255, 255, lost + 1))
            with m.Else():
                m.d.sync += cut.eq(1)
        return m


class DVPConfigLayout(data.StructLayout):
    """Run-time settings (pipeline domain): frame size the pipeline is configured for, format, byte order."""

    def __init__(self, max_width: int = _DEFAULT.max_width, max_height: int = _DEFAULT.max_height):
        super().__init__({
            "enable": 1, "format": PixelFormat, "swap": 1,
            "width": width_bits(max_width), "height": height_bits(max_height),
        })


class DVPInput(wiring.Component):
    """Camera input: DVP pins (``pclk`` domain) in, :data:`PixelLayout` frames (``sync`` domain) out.

    Ports: ``pads`` (pins, PCLK domain), ``laser`` (the laser strobe's state, PCLK domain), ``config``
    (:class:`DVPConfigLayout`, sampled at each start-of-frame), ``accept`` (the pipeline can take a new frame
    now), ``o`` pixels, ``frame_laser`` (the laser's state during the frame at ``o``, from before its first
    pixel until the next frame's), ``errors`` (sticky, :data:`DVPErrorLayout`), ``clear_errors``;
    measurements of the sensor's latest complete frame:
    ``width`` (pixels of its first line), ``height`` (lines), ``frame_period`` (pipeline clocks between
    VSYNC rising edges); counters ``frames`` (frames forwarded) and ``dropped``.
    """

    def __init__(self, *, max_width: int = _DEFAULT.max_width, max_height: int = _DEFAULT.max_height,
                 fifo_depth: int = 32, pclk_domain: str = "pclk") -> None:
        self.max_width, self.max_height = max_width, max_height
        self.fifo_depth, self.pclk_domain = fifo_depth, pclk_domain
        super().__init__({
            "pads": In(DVPPads),
            "laser": In(LaserStateLayout),
            "config": In(DVPConfigLayout(max_width, max_height)),
            "accept": In(1),
            "o": Out(stream.Signature(PixelLayout)),
            "frame_laser": Out(LaserStateLayout),
            "errors": Out(DVPErrorLayout),
            "clear_errors": In(1),
            "width": Out(MEASURE_BITS),
            "height": Out(MEASURE_BITS),
            "frame_period": Out(PERIOD_BITS),
            "frames": Out(COUNT_BITS),
            "dropped": Out(COUNT_BITS),
        })

    def elaborate(self, platform: object) -> Module:
        m = Module()
        pclk = self.pclk_domain
        capture = DVPCapture()
        m.submodules.capture = DomainRenamer({"sync": pclk})(capture)
        m.submodules.fifo = q = AsyncQueue(width=DVPWordLayout.size, depth=self.fifo_depth, w_domain=pclk)
        m.submodules.vsync = vsync = cdc.PulseSynchronizer(i_domain=pclk, o_domain="sync")
        m.d.comb += [capture.pads.vsync.eq(self.pads.vsync), capture.pads.href.eq(self.pads.href),
                     capture.pads.data.eq(self.pads.data), capture.laser.eq(self.laser)]
        m.d.comb += [
            q.w_data.eq(capture.w_data), q.w_en.eq(capture.w_en), capture.w_rdy.eq(q.w_rdy),
            vsync.i.eq(capture.vsync_rise),
        ]
        # A register slice at the FIFO's head: the decisions below would otherwise chain into the FIFO's read
        # pointer, its LUT-RAM read and its output register in one clock (the longest path of a camera build).
        m.submodules.head = head = SkidBuffer(DVPWordLayout)
        m.d.comb += [head.i.valid.eq(q.r_rdy), head.i.payload.eq(q.r_data), q.r_en.eq(head.i.ready)]
        word = head.o.payload
        self._frame_period(m, vsync.o)

        # Start-of-frame decision, made while the frame's first word waits at the FIFO's head.
        forwarding, decided = Signal(), Signal()
        fmt, swap = Signal(PixelFormat), Signal()
        new_frame = head.o.valid & word.sof & ~word.vsync & ~decided
        take = self.config.enable & self.accept
        with m.If(new_frame):
            m.d.sync += [decided.eq(1), forwarding.eq(take), self.frame_laser.eq(word.laser),
                         fmt.eq(self.config.format), swap.eq(self.config.swap)]
            with m.If(~take & self.config.enable):
                m.d.sync += self.dropped.eq(self.dropped + 1)
        marker = word.bytes.marker
        undelivered = forwarding & marker.cut  # the frame being forwarded arrived cut: it was not delivered
        with m.If(head.o.valid & word.vsync & (marker.cut | (marker.lost != 0))):
            m.d.sync += [self.errors.overflow.eq(1), self.dropped.eq(self.dropped + undelivered + marker.lost)]
        # a frame taken (at its first word) or taken back (at a marker, a VSYNC word): which of the two is the
        # head word's own flip-flop, so only the enable waits for the decisions
        with m.If((new_frame & take) | (head.o.valid & word.vsync & undelivered)):
            m.d.sync += self.frames.eq(Mux(word.vsync, self.frames - 1, self.frames + 1))

        m.d.comb += self.o.payload.eq(self._decode(m, word, fmt, swap))
        # RAW8: the odd lines hold no red sites; they pass the FIFO and are measured by nobody
        odd_line = Signal()
        skip = Signal()  # ``(fmt == RAW8_RED) & odd_line``, kept as a flip-flop: it is in front of the FIFO's read
        with m.If(head.o.valid & word.vsync):
            m.d.comb += head.o.ready.eq(1)
            m.d.sync += forwarding.eq(0)  # pixels before the next start-of-frame belong to no frame
        with m.Elif(~new_frame):
            with m.If(forwarding & ~skip):
                m.d.comb += [self.o.valid.eq(head.o.valid), head.o.ready.eq(self.o.ready)]
            with m.Else():
                m.d.comb += head.o.ready.eq(1)  # a frame not taken (or no frame yet) drains at full speed
        popped = head.o.ready & head.o.valid
        with m.If(popped & word.sof):
            m.d.sync += decided.eq(0)
        with m.If(new_frame):
            m.d.sync += [odd_line.eq(0), skip.eq(0)]
        with m.Elif(popped & ~word.vsync & word.eol):
            m.d.sync += [odd_line.eq(~odd_line), skip.eq((fmt == PixelFormat.RAW8_RED) & ~odd_line)]
        # the measurement runs a clock behind, on registered copies of what it needs: its counters' enables
        # would otherwise end the forwarding decision's path
        seen = Signal(DVPWordLayout)
        seen_popped, seen_skip, seen_new = Signal(), Signal(), Signal()
        m.d.sync += [seen.vsync.eq(word.vsync), seen.eol.eq(word.eol), seen.bytes.marker.cut.eq(word.bytes.marker.cut),
                     seen_popped.eq(popped), seen_skip.eq(skip), seen_new.eq(new_frame)]
        self._measure(m, seen, seen_popped, seen_skip, seen_new)
        with m.If(self.clear_errors):
            m.d.sync += self.errors.eq(0)
        return m

    def _decode(self, m: Module, word: data.View, fmt: Signal, swap: Signal) -> data.View:
        """The word's RGB888 pixel and framing (:func:`plazer.pixelformat.dvp_pixels`); in RAW8 the first
        byte of a pair is the red site (second with ``swap``), taken as Y is."""
        px = Signal(PixelLayout)
        b = word.bytes.pixel
        first = Mux(swap, b.second_byte, b.first_byte)
        second = Mux(swap, b.first_byte, b.second_byte)
        r5, g6, b5 = first[3:8], (first[0:3] << 3) | second[5:8], second[0:5]
        with m.If(fmt == PixelFormat.RGB565):
            m.d.comb += [px.r.eq((r5 << 3) | r5[2:5]), px.g.eq((g6 << 2) | g6[4:6]), px.b.eq((b5 << 3) | b5[2:5])]
        with m.Else():
            m.d.comb += [px.r.eq(first), px.g.eq(first), px.b.eq(first)]
        m.d.comb += [px.first.eq(word.sof), px.last.eq(word.eol)]
        return px

    def _frame_period(self, m: Module, vsync_rise: Signal) -> None:
        count = Signal(PERIOD_BITS)
        seen = Signal()
        with m.If(vsync_rise):
            m.d.sync += [count.eq(1), seen.eq(1)]
            with m.If(seen):
                m.d.sync += self.frame_period.eq(count)
        with m.Elif(count != (1 << PERIOD_BITS) - 1):
            m.d.sync += count.eq(count + 1)

    def _measure(self, m: Module, word: data.View, popped: Signal, skip: Signal, new_frame: Signal) -> None:
        """Size of every frame that passes the FIFO (taken or not): the sensor's, not the pipeline's (in RAW8
        its red sites': ``skip`` marks the odd lines, which are not counted).

        A frame closes at its VSYNC marker; one that arrived cut (FIFO overflow) says nothing about the
        sensor, so it neither updates the measurements nor sets ``size_mismatch``.
        """
        cols, lines, first_width = Signal(MEASURE_BITS), Signal(MEASURE_BITS), Signal(MEASURE_BITS)
        cols_1 = Signal(MEASURE_BITS + 1, init=1)  # ``cols + 1``, kept by itself: no adder before the compare
        in_frame, bad_line = Signal(), Signal()
        top = (1 << MEASURE_BITS) - 1
        with m.If(popped & word.vsync & in_frame):
            m.d.sync += in_frame.eq(0)
            with m.If(~word.bytes.marker.cut):
                m.d.sync += [self.width.eq(first_width), self.height.eq(lines)]
                with m.If(bad_line | (lines != self.config.height)):
                    m.d.sync += self.errors.size_mismatch.eq(1)
        with m.If(new_frame):
            m.d.sync += [lines.eq(0), cols.eq(0), cols_1.eq(1), in_frame.eq(1), bad_line.eq(0)]
        with m.Elif(popped & in_frame & ~word.vsync & ~skip):
            with m.If(word.eol):
                m.d.sync += [cols.eq(0), cols_1.eq(1), lines.eq(Mux(lines == top, top, lines + 1))]
                with m.If(lines == 0):
                    m.d.sync += first_width.eq(cols_1)
                with m.If(cols_1 != self.config.width):
                    m.d.sync += bad_line.eq(1)
            with m.Elif(cols != top):
                m.d.sync += [cols.eq(cols_1), cols_1.eq(cols_1 + 1)]
