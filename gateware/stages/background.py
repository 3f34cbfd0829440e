"""Background store: a laser-off frame's intensity kept in block RAM and subtracted from the laser-on frames.

Counterpart: :func:`plazer.model.background_intensity`.  Per frame (:class:`plazer.spec.BackgroundMode`,
sampled when the frame's first token enters): ``OFF`` passes the intensity, ``STORE`` passes it and keeps
it, ``SUBTRACT`` sends ``max(0, I - kept)``.  Pixels are kept in raster order by their index in the frame,
so a stored frame and the frames it is subtracted from must have the same size (a live stream's frames do).

The store is banks of 16384 pixels, each :class:`~plazer.gateware.bram.BlockRAM` (8 DP16KD in their
16384x1 shape, with their own output registers), so the only logic on the read path is one registered
bank choice: a 640x480 store is 19 banks, 152 DP16KD.  Latency 5: the pixel index, the block RAM's two
clocks, the bank choice, the subtraction.
"""

from __future__ import annotations

from amaranth.hdl import Array, Module, Mux, ShapeLike, Signal, Value
from amaranth.lib import data

from plazer import spec

from ..bram import BlockRAM
from ._common import Latch, delay
from .stage import TokenStage

__all__ = ["BackgroundStore"]

BANK_PIXELS = 1 << 14


class BackgroundStore(TokenStage):
    """Intensity tokens in and out; ``config`` is the frame's :class:`~plazer.spec.BackgroundMode`.

    ``max_width * max_height`` may be at most :data:`plazer.spec.BACKGROUND_MAX_PIXELS`.
    """

    PREFIX = "bg"

    def __init__(self, tag_shape: ShapeLike = 0, *, max_width: int = spec.DEFAULT_GEOMETRY.max_width,
                 max_height: int = spec.DEFAULT_GEOMETRY.max_height):
        self.pixels = max_width * max_height
        if self.pixels > spec.BACKGROUND_MAX_PIXELS:
            raise ValueError(f"a background store holds at most {spec.BACKGROUND_MAX_PIXELS} pixels "
                             f"(640x480), not {max_width}x{max_height}")
        super().__init__(spec.INTENSITY_BITS, spec.INTENSITY_BITS, spec.BackgroundMode,
                         1 + BlockRAM.READ_LATENCY + 2,
                         max_width=max_width, max_height=max_height, tag_shape=tag_shape)

    def datapath(self, m: Module, valid: list[Value], marks: list[data.View], config: Latch,
                 platform: object) -> Value:
        value = Signal(spec.INTENSITY_BITS, name="bg_value")
        index = Signal(range(self.pixels), name="bg_index")  # the level-1 token's pixel index in its frame
        m.d.sync += value.eq(self.i.payload.value)
        with m.If(valid[0]):
            m.d.sync += index.eq(Mux(marks[0].first, 0, index + 1))

        offset_bits = (min(self.pixels, BANK_PIXELS) - 1).bit_length()
        bank = index[offset_bits:]
        store = valid[1] & (config.at(1) == spec.BackgroundMode.STORE)
        # The write is a clock behind the read (a frame either stores or subtracts, so they never meet): each
        # bank's write enable leaves a flip-flop, not the bank decode, on its way across the chip to the
        # bank's block RAMs (the decode then the route was a camera build's longest path, 10.1 ns).
        waddr = Signal.like(index, name="bg_waddr")
        wdata = Signal.like(value, name="bg_wdata")
        m.d.sync += [waddr.eq(index), wdata.eq(value)]
        kept = []
        for k in range(-(-self.pixels // BANK_PIXELS)):
            ram = BlockRAM(spec.INTENSITY_BITS, min(BANK_PIXELS, self.pixels - k * BANK_PIXELS), f"bg_bank{k}")
            m.submodules[f"bank{k}"] = ram
            we = Signal(name=f"bg_we{k}")
            m.d.sync += we.eq(store & (bank == k))
            m.d.comb += [ram.waddr.eq(waddr), ram.wdata.eq(wdata), ram.we.eq(we), ram.raddr.eq(index)]
            kept.append(ram.rdata)

        level = 1 + BlockRAM.READ_LATENCY
        chosen = Signal(spec.INTENSITY_BITS, name="bg_kept")
        if len(kept) == 1:
            m.d.sync += chosen.eq(kept[0])
        else:
            m.d.sync += chosen.eq(Array(kept)[delay(m, bank, BlockRAM.READ_LATENCY, "bg_bank")])
        now = delay(m, value, level, "bg_now")  # the token's intensity at level ``level + 1``
        diff = Signal(spec.INTENSITY_BITS + 1, name="bg_diff")
        m.d.comb += diff.eq(now - chosen)
        out = Signal(spec.INTENSITY_BITS, name="bg_out")
        subtract = config.at(level + 1) == spec.BackgroundMode.SUBTRACT
        m.d.sync += out.eq(Mux(subtract, Mux(diff[-1], 0, diff[: spec.INTENSITY_BITS]), now))
        return out
