"""The PLazeR SoC register map, as data: the single source of the CSR bank, the C header, the docs and the driver.

Everything a register is - name, byte offset, fields, access type, reset value, one-line doc - is written here
once.  :mod:`plazer.gateware.csr` elaborates the CSR bank from it, :mod:`plazer.codegen` writes
``firmware/include/plazer_regs.h`` and ``docs/registers.md`` from it, and :mod:`plazer.device` takes its
offsets and masks from it, so firmware, gateware and host can never disagree about a bit.

Widths and limits come from :mod:`plazer.spec`; nothing numeric that the spec defines is typed again here.

Bus: Wishbone B4 classic, 32-bit data, byte addresses in this map (the bus itself carries word addresses,
``adr = byte_offset >> 2``).  Every access is a full 32-bit word; ``sel`` is ignored.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

from . import spec

__all__ = [
    "Access",
    "Field",
    "Register",
    "Window",
    "RegisterMap",
    "REGMAP",
    "ID_MAGIC",
    "UNMAPPED_VALUE",
    "FIFO_DEPTH",
    "ADDR_BYTES",
    "pixel_words",
    "pack_pixels",
]


class Access(enum.Enum):
    """What a bus access does to a field."""

    RO = "RO"  # read-only: driven by hardware, writes ignored
    RW = "RW"  # read-write storage
    W1C = "W1C"  # sticky: hardware sets, writing 1 clears (a set in the same cycle wins, no event is lost)
    PULSE = "PULSE"  # write-1-to-trigger: a one-cycle strobe, reads as 0
    WO = "WO"  # write-only data port (the pixel FIFO): each write pushes the whole word, reads as 0


@dataclass(frozen=True)
class Field:
    name: str
    lsb: int
    width: int
    access: Access
    doc: str
    reset: int | None = 0  # None: value is driven by the hardware (elaboration parameter or live status)
    locked: bool = False  # a write that would change it while STATUS.BUSY is ignored and flags BUSY_WRITE

    @property
    def mask(self) -> int:
        """Mask of the field in its register (already shifted)."""
        return ((1 << self.width) - 1) << self.lsb

    @property
    def max(self) -> int:
        return (1 << self.width) - 1


@dataclass(frozen=True)
class Register:
    name: str
    offset: int  # byte offset
    doc: str
    fields: tuple[Field, ...]

    @property
    def reset(self) -> int:
        """Reset value (fields with a hardware-driven value count as 0)."""
        return sum((f.reset or 0) << f.lsb for f in self.fields)

    @property
    def access(self) -> str:
        """Register-level summary, e.g. ``RW`` or ``RO/W1C`` for mixed registers."""
        kinds = []
        for f in self.fields:
            if f.access.value not in kinds:
                kinds.append(f.access.value)
        return "/".join(kinds)

    def field(self, name: str) -> Field:
        for f in self.fields:
            if f.name == name:
                return f
        raise KeyError(f"{self.name} has no field {name}")


@dataclass(frozen=True)
class Window:
    """A read-only memory window onto the results buffer: two 16-bit positions per 32-bit word."""

    name: str
    offset: int  # byte offset
    words: int  # mapped words; reads beyond are unmapped
    entries: int  # positions it holds (spec maximum)
    doc: str

    @property
    def size(self) -> int:
        """Bytes the window reserves in the address space (a power of two, so decoding is a compare of high bits)."""
        return 1 << (self.words * 4 - 1).bit_length()


@dataclass(frozen=True)
class RegisterMap:
    registers: tuple[Register, ...]
    windows: tuple[Window, ...]
    constants: dict = field(default_factory=dict)

    def __getitem__(self, name: str) -> Register:
        for r in self.registers:
            if r.name == name:
                return r
        raise KeyError(name)

    def window(self, name: str) -> Window:
        for w in self.windows:
            if w.name == name:
                return w
        raise KeyError(name)

    def addr(self, name: str) -> int:
        try:
            return self[name].offset
        except KeyError:
            return self.window(name).offset

    def validate(self) -> None:
        """Offsets aligned and unique, fields inside 32 bits and not overlapping, reset values in range."""
        seen: dict[int, str] = {}
        for r in self.registers:
            assert r.offset % 4 == 0, f"{r.name} offset not word aligned"
            assert r.offset < CSR_BYTES, f"{r.name} outside the CSR region"
            assert r.offset not in seen, f"{r.name} overlaps {seen.get(r.offset)}"
            seen[r.offset] = r.name
            used = 0
            for f in r.fields:
                assert 0 <= f.lsb and f.lsb + f.width <= 32, f"{r.name}.{f.name} outside 32 bits"
                assert not used & f.mask, f"{r.name}.{f.name} overlaps another field"
                used |= f.mask
                if f.reset is not None:
                    assert 0 <= f.reset <= f.max, f"{r.name}.{f.name} reset {f.reset} does not fit"
                if f.access is Access.WO:
                    assert len(r.fields) == 1, "a WO data port is a register of its own"
        end = CSR_BYTES
        for w in sorted(self.windows, key=lambda w: w.offset):
            assert w.offset >= end and w.offset % w.size == 0, f"window {w.name} misplaced"
            assert w.words * 2 >= w.entries
            end = w.offset + w.size
        assert end <= ADDR_BYTES


# ----------------------------------------------------------------------------------------------------------------
# Constants of the map

ID_MAGIC = 0x504C5A52  # ASCII "PLZR": a bus that reads this talks to a PLazeR SoC
UNMAPPED_VALUE = 0xBADADD55  # what a read of an unmapped address returns (and ERRORS.UNMAPPED is set)
FIFO_DEPTH = 512  # pixel FIFO depth in 32-bit words (one 512 x 36 block RAM on ECP5)
CSR_BYTES = 0x800  # the register block
ADDR_BYTES = 0x2000  # the whole SoC: 8 KiB, word address width 11
PIXEL_BYTES = spec.CHANNELS * spec.PIXEL_BITS // 8  # 3: RGB888


def pixel_words(width: int, height: int) -> int:
    """32-bit words one frame takes at the pixel port: the RGB888 byte stream packed 4 bytes per word."""
    return (width * height * PIXEL_BYTES + 3) // 4


def pack_pixels(frame: object) -> object:
    """A (H, W, 3) uint8 frame as the pixel port's words (uint32 array, little-endian byte order, zero padded).

    Byte ``k`` of the frame's raw R,G,B,R,G,B... stream is bits ``8*(k%4)+7 .. 8*(k%4)`` of word ``k//4``, so on a
    little-endian host the packing is a plain ``memcpy`` of the frame buffer.
    """
    import numpy as np

    raw = np.ascontiguousarray(frame, dtype=np.uint8).reshape(-1)
    pad = (-len(raw)) % 4
    if pad:
        raw = np.concatenate([raw, np.zeros(pad, dtype=np.uint8)])
    return raw.view("<u4").astype(np.uint32)


_W = spec.MAX_WIDTH.bit_length()  # 10: frame width field
_H = spec.MAX_HEIGHT.bit_length()  # 9
_TAPS = spec.MAX_TAPS.bit_length()  # 4
_N_COEF = spec.MAX_TAPS // 2 + 1  # 8: centre tap + one per distance
_IDENTITY = 1 << spec.DEFAULT_COEF_SHIFT  # reset kernel: centre tap only (no blur), valid for any device taps
_CW = spec.CHANNEL_WEIGHT_BITS

RO, RW, W1C, PULSE, WO = Access.RO, Access.RW, Access.W1C, Access.PULSE, Access.WO


def _reg(name: str, offset: int, doc: str, *fields: Field) -> Register:
    return Register(name, offset, doc, tuple(fields))


def _value(width: int, access: Access, doc: str, reset: int | None = 0, locked: bool = False) -> Field:
    return Field("VALUE", 0, width, access, doc, reset, locked)


_REGISTERS = (
    _reg("ID", 0x000, "Fixed magic: reads 0x504C5A52 (\"PLZR\") on every PLazeR SoC.",
         _value(32, RO, "The magic number.", ID_MAGIC)),
    _reg("VERSION", 0x004, "Version of plazer.spec the gateware implements; refuse a different major.",
         Field("MINOR", 0, 8, RO, "spec.SPEC_VERSION_MINOR", spec.SPEC_VERSION_MINOR),
         Field("MAJOR", 8, 8, RO, "spec.SPEC_VERSION_MAJOR", spec.SPEC_VERSION_MAJOR)),
    _reg("CAPS", 0x008, "What this bitstream was elaborated for.",
         Field("MAX_WIDTH", 0, 12, RO, "Largest FRAME_WIDTH accepted.", None),
         Field("MAX_HEIGHT", 12, 12, RO, "Largest FRAME_HEIGHT accepted.", None),
         Field("TAPS", 24, _TAPS, RO, "Kernel taps K (odd); COEF0..COEF(K/2) are used.", None)),
    _reg("FIFO_DEPTH", 0x00C, "Pixel FIFO depth in words (a write to a full FIFO overflows).",
         _value(16, RO, "Depth in 32-bit words.", None)),
    _reg("CTRL", 0x010, "Control: strobes, interrupt enable, modes.",
         Field("START", 0, 1, PULSE, "Arm one frame: latch FRAME_*, expect pixel_words(W,H) words, set BUSY."),
         Field("ABORT", 1, 1, PULSE, "Drop the current frame, flush the FIFO, clear BUSY."),
         Field("SOFT_RESET", 2, 1, PULSE, "Reset the whole SoC (all registers to reset values) in one cycle."),
         Field("IRQ_EN", 8, 1, RW, "Drive the IRQ line while STATUS.DONE or any ERRORS bit is set."),
         Field("WEIGHT_MODE", 16, 1, RW, "spec.WeightMode: 0 sub-pixel, 1 binary.",
               int(spec.WeightMode.SUBPIXEL), locked=True),
         Field("SEGMENT_MODE", 17, 1, RW, "spec.SegmentMode: 0 all lit pixels, 1 strongest segment.",
               int(spec.SegmentMode.STRONGEST), locked=True)),
    _reg("STATUS", 0x014, "Status; DONE is the frame-complete event.",
         Field("BUSY", 0, 1, RO, "A frame is armed or being processed.", None),
         Field("DONE", 1, 1, W1C, "A frame's results were committed to the windows (also cleared by START)."),
         Field("ERROR", 2, 1, RO, "Any ERRORS bit is set.", None),
         Field("IRQ", 3, 1, RO, "State of the IRQ line.", None)),
    _reg("ERRORS", 0x018, "Sticky error flags; write 1 to clear. Every bad bus input lands here.",
         Field("UNMAPPED", 0, 1, W1C, "Access to an unmapped address (reads return 0xBADADD55)."),
         Field("BUSY_WRITE", 1, 1, W1C, "A configuration write while BUSY was ignored."),
         Field("START_BUSY", 2, 1, W1C, "START while BUSY was ignored."),
         Field("BAD_CONFIG", 3, 1, W1C, "START refused: FRAME_WIDTH/HEIGHT is 0 or above CAPS (unconfigured)."),
         Field("PIXEL_IDLE", 4, 1, W1C, "Pixel word with no frame armed, or beyond the frame's words: dropped."),
         Field("FIFO_OVERFLOW", 5, 1, W1C, "Pixel word written to a full FIFO: dropped and the frame aborted."),
         Field("FRAMING", 6, 1, W1C, "The pipeline flagged a framing error (details in PIPE_ERRORS)."),
         ),
    _reg("PIPE_ERRORS", 0x01C, "The pipeline's own sticky framing flags (cleared with ERRORS.FRAMING).",
         _value(16, RO, "Bit i = field i of the pipeline's ErrorLayout (docs/gateware.md).", None)),
    _reg("FRAME_WIDTH", 0x020, "Frame width in pixels (1..CAPS.MAX_WIDTH).",
         _value(_W + 2, RW, "Width; 0 after reset so START refuses an unconfigured SoC.", 0, True)),
    _reg("FRAME_HEIGHT", 0x024, "Frame height in pixels (1..CAPS.MAX_HEIGHT).",
         _value(_H + 3, RW, "Height; 0 after reset.", 0, True)),
    _reg("THRESHOLD", 0x028, "Weight threshold on the blurred intensity.",
         _value(spec.THRESHOLD_BITS, RW, "Threshold t.", spec.DEFAULT_THRESHOLD, True)),
    _reg("MIN_WEIGHT", 0x02C, "Smallest S0 a column/row needs to report a position.",
         _value(spec.MIN_WEIGHT_BITS, RW, "Minimum weight.", spec.DEFAULT_MIN_WEIGHT, True)),
    _reg("CHANNEL_WEIGHTS", 0x030, "Intensity = (R*wr + G*wg + B*wb) >> 8, each weight 0..256.",
         Field("R", 0, _CW, RW, "Red weight.", spec.DEFAULT_CHANNEL_WEIGHTS[0], True),
         Field("G", 10, _CW, RW, "Green weight.", spec.DEFAULT_CHANNEL_WEIGHTS[1], True),
         Field("B", 20, _CW, RW, "Blue weight.", spec.DEFAULT_CHANNEL_WEIGHTS[2], True)),
    _reg("COEF_SHIFT", 0x034, "Normalisation shift of both blur passes.",
         _value(spec.SHIFT_BITS, RW, "Shift.", spec.DEFAULT_COEF_SHIFT, True)),
    *(
        _reg(f"COEF{d}", 0x040 + 4 * d,
             f"Kernel coefficient at distance {d} from the centre{' (the centre tap)' if d == 0 else ''}"
             " (unused when d > CAPS.TAPS/2).",
             _value(spec.COEF_BITS, RW, "Coefficient.", _IDENTITY if d == 0 else 0, True))
        for d in range(_N_COEF)
    ),
    _reg("FRAME_COUNT", 0x060, "Frames whose results were committed since reset.",
         _value(32, RO, "Count (wraps).", None)),
    _reg("CYCLES", 0x064, "Clock cycles from START to DONE of the last frame (counts live while BUSY).",
         _value(32, RO, "Cycles.", None)),
    _reg("STALL_CYCLES", 0x068, "Cycles of CYCLES in which the pipeline wanted a pixel the bus had not delivered.",
         _value(32, RO, "Stall cycles.", None)),
    _reg("FIFO_LEVEL", 0x06C, "Words waiting in the pixel FIFO; free space = FIFO_DEPTH - FIFO_LEVEL.",
         _value(16, RO, "Level.", None)),
    _reg("PIXEL", 0x080, "Pixel input port: RGB888 byte stream packed 4 bytes per word, little-endian.",
         Field("DATA", 0, 32, WO, "Bytes 4k..4k+3 of the frame's R,G,B,R,G,B... stream (last word zero padded).")),
)

_WINDOWS = (
    Window("COLS", 0x0800, (spec.MAX_WIDTH + 1) // 2, spec.MAX_WIDTH,
           "Column positions of the last committed frame: word i = pos[2i] | pos[2i+1] << 16 (Q10.6, 0xFFFF none)."),
    Window("ROWS", 0x1000, (spec.MAX_HEIGHT + 1) // 2, spec.MAX_HEIGHT,
           "Row positions of the last committed frame: word i = pos[2i] | pos[2i+1] << 16 (Q10.6, 0xFFFF none)."),
)

REGMAP = RegisterMap(
    registers=_REGISTERS,
    windows=_WINDOWS,
    constants={
        "ID_MAGIC": ID_MAGIC,
        "UNMAPPED_VALUE": UNMAPPED_VALUE,
        "ADDR_BYTES": ADDR_BYTES,
        "CSR_BYTES": CSR_BYTES,
        "FIFO_DEPTH": FIFO_DEPTH,
        "PIXEL_BYTES": PIXEL_BYTES,
        "SPEC_VERSION_MAJOR": spec.SPEC_VERSION_MAJOR,
        "SPEC_VERSION_MINOR": spec.SPEC_VERSION_MINOR,
        "MAX_WIDTH": spec.MAX_WIDTH,
        "MAX_HEIGHT": spec.MAX_HEIGHT,
        "MAX_TAPS": spec.MAX_TAPS,
        "N_COEF": _N_COEF,
        "POS_NO_RETURN": spec.POS_NO_RETURN,
        "POS_FRAC_BITS": spec.POS_FRAC_BITS,
    },
)
REGMAP.validate()
