"""The PLazeR SoC register map: every register a small declaration, the one source of all register facts.

A register is a class deriving from :class:`Register`, with its byte offset as a class keyword, its doc line
as the docstring and one :class:`Field` per field as class attributes (in bit order; ``at=`` leaves a gap)::

    class Errors(Register, offset=0x018):
        \"\"\"Sticky error flags; write 1 to clear.\"\"\"
        unmapped = Field(W1C, 1, "Access to an unmapped address.")
        busy_write = Field(W1C, 1, "A configuration write while BUSY was ignored.")

A field has an access (:class:`Access`: RO, RW, W1C with a hardware set input, PULSE, WO), a shape (a width,
or an :mod:`amaranth.lib.enum` enumeration such as :class:`plazer.spec.WeightMode`), a reset value, a doc line
and, for configuration, ``locked`` (refused while the SoC is busy).  This is the idea of amaranth-soc's
``csr.Register``/``csr.Field`` and of maia-hdl's register descriptions, written here: amaranth-soc is not in
the Python package index, and the bank needs two things of its own (the busy lock and the refusal of values
that do not fit, below).

Everything derived is derived from this module and nothing else: :mod:`plazer.gateware.csr` elaborates the
CSR bank from it (``bank.errors.fifo_overflow.set``), :mod:`plazer.codegen` writes
``firmware/include/plazer_regs.h``, ``firmware/include/plazer_regs.json`` and ``docs/registers.md``, and
:mod:`plazer.regs` builds the typed host accessors (``dev.regs.threshold.write(80)``).  No other file
writes an address, a field offset or a mask.  Widths and limits come from :mod:`plazer.spec`.

Writes that do not fit are refused, never cut: a write to a register holding RW storage with a 1 in a bit no
field covers (a value too wide for its field), a field value above the field's ``limit`` or an enum value
that names no member changes nothing (no field is stored, no strobe fires) and sets ``ERRORS.BAD_VALUE``.

Bus: Wishbone B4 classic, 32-bit data, byte addresses in this map (the bus itself carries word addresses,
``adr = byte_offset >> 2``).  Every access is a full 32-bit word; ``sel`` is ignored.
"""

from __future__ import annotations

import enum
import functools
import inspect
import re
import types
from collections.abc import Iterator
from dataclasses import dataclass

from . import spec
from .pixelformat import PixelFormat

__all__ = [
    "Access",
    "Field",
    "Register",
    "ResultsArea",
    "ResultsSpace",
    "BuildParams",
    "RegisterMap",
    "REGMAP",
    "for_build",
    "ID_MAGIC",
    "UNMAPPED_VALUE",
    "FIFO_DEPTH",
    "COEFS",
    "CSR_BYTES",
    "ADDR_BYTES",
    "WINDOW_BASE",
    "WINDOW_STRIDE",
    "PIXEL_BYTES",
    "pixel_words",
    "pack_pixels",
]


class Access(enum.Enum):
    """What a bus access does to a field."""

    RO = "RO"  # read-only: driven by hardware (or a constant of the build), writes ignored
    RW = "RW"  # read-write storage
    W1C = "W1C"  # sticky: hardware sets, writing 1 clears (a set in the same cycle wins, no event is lost)
    PULSE = "PULSE"  # write-1-to-trigger: a one-cycle strobe, reads as 0
    WO = "WO"  # write-only data port (the pixel FIFO): each write pushes the whole word, reads as 0


RO, RW, W1C, PULSE, WO = Access.RO, Access.RW, Access.W1C, Access.PULSE, Access.WO

_UNSET = object()


class Field:
    """One field of a register, declared as a class attribute of a :class:`Register`.

    ``shape`` is a width in bits or an :mod:`amaranth.lib.enum` enumeration with a shape (the field then holds
    one of its members; a write of any other value is refused).  ``reset`` defaults to 0, except for RO fields,
    where the default ``None`` means "driven by the hardware" and a number means a constant of every build
    (ID, VERSION).  ``limit`` is the largest value a write may store (default: what the width holds).
    ``at`` places the field at a bit (default: right after the previous field).  The register binds
    :attr:`name` (the attribute name in capitals, as C and the docs spell it) and :attr:`lsb`.
    """

    def __init__(self, access: Access, shape: int | type, doc: str, *, reset: object = _UNSET,
                 limit: int | None = None, at: int | None = None, locked: bool = False) -> None:
        if isinstance(shape, int):
            self.width, self.enum = shape, None
        else:
            self.width, self.enum = shape.as_shape().width, shape
        self.shape = shape
        self.access = access
        self.doc = doc
        if reset is _UNSET:
            reset = None if access is RO else 0
        self.reset: int | None = None if reset is None else int(reset)
        self.limit = self.max if limit is None else limit
        self.locked = locked
        self.lsb: int = -1 if at is None else at
        self._at = at
        self.attr = ""  # Python attribute name (lower case)
        self.name = ""  # name in the header, the JSON map and the docs (upper case)
        self.register: Register | None = None

    def _bind(self, attr: str, pos: int) -> int:
        if self.attr:
            raise ValueError(f"field {self.name} is declared twice")
        self.attr, self.name = attr, attr.upper()
        self.lsb = pos if self._at is None else self._at
        return self.lsb + self.width

    @property
    def mask(self) -> int:
        """Mask of the field in its register (already shifted)."""
        return ((1 << self.width) - 1) << self.lsb

    @property
    def max(self) -> int:
        """Largest value the field's width holds."""
        return (1 << self.width) - 1

    @property
    def hw_driven(self) -> bool:
        """An RO field whose value the hardware drives (rather than a constant of the map)."""
        return self.access is RO and self.reset is None

    @property
    def writable(self) -> bool:
        return self.access is not RO

    @property
    def values(self) -> dict[str, int] | None:
        """Names and values of an enum-shaped field's members."""
        return None if self.enum is None else {m.name: int(m.value) for m in self.enum}

    def accepts(self, value: int) -> bool:
        """Whether a write may store ``value`` in this field (what the bank and the C register model check)."""
        if not 0 <= value <= self.limit:
            return False
        return self.enum is None or value in self.values.values()

    def extract(self, reg_value: int) -> int:
        return (reg_value & self.mask) >> self.lsb

    def __repr__(self) -> str:
        reg = self.register.name if self.register is not None else "?"
        return f"<Field {reg}.{self.name} [{self.lsb + self.width - 1}:{self.lsb}] {self.access.value}>"


_DECLARED: list[type] = []  # every Register subclass, so validate() can tell one left out of the map


def _upper_snake(camel: str) -> str:
    return re.sub(r"(?<=[a-z0-9])(?=[A-Z])", "_", camel).upper()


class Register:
    """Base of the register declarations.  Subclass with ``offset=`` (bytes) and, optionally, ``name=``
    (default: the class name in upper snake case, ``FrameWidth`` -> ``FRAME_WIDTH``).

    An instance of the subclass is what the map holds; its fields are reachable by attribute
    (``REGMAP.errors.fifo_overflow``) and by name (``REGMAP["ERRORS"].field("FIFO_OVERFLOW")``).
    """

    name: str
    attr: str
    offset: int
    doc: str
    fields: tuple[Field, ...] = ()
    #: a register the build lacks (a window beyond PIPE_CAPS.WINDOWS): it reads 0 and refuses every write
    refuses: bool = False

    def __init_subclass__(cls, *, offset: int, name: str | None = None, refuses: bool = False,
                          per_build: bool = False, **kw: object) -> None:
        super().__init_subclass__(**kw)
        cls.offset = offset
        cls.refuses = refuses
        cls.per_build = per_build  # made by for_build for one build's limits, not declared once for all
        cls.name = name or _upper_snake(cls.__name__)
        cls.attr = cls.name.lower()
        cls.doc = " ".join(inspect.cleandoc(cls.__doc__ or "").split())
        fields = []
        pos = 0
        for attr, v in list(vars(cls).items()):
            if isinstance(v, Field):
                pos = v._bind(attr, pos)
                fields.append(v)
        cls.fields = tuple(fields)
        _DECLARED.append(cls)

    def __init__(self) -> None:
        for f in self.fields:
            f.register = self

    def __iter__(self) -> Iterator[Field]:
        return iter(self.fields)

    def field(self, name: str) -> Field:
        for f in self.fields:
            if f.name == name or f.attr == name:
                return f
        raise KeyError(f"{self.name} has no field {name}")

    @property
    def reset(self) -> int:
        """Reset value (fields with a hardware-driven value count as 0)."""
        return sum((f.reset or 0) << f.lsb for f in self.fields)

    @property
    def access(self) -> str:
        """Register-level summary, e.g. ``RW`` or ``RO/W1C`` for mixed registers."""
        kinds: list[str] = []
        for f in self.fields:
            if f.access.value not in kinds:
                kinds.append(f.access.value)
        return "/".join(kinds)

    @property
    def single(self) -> bool:
        """A register whose only field is its value (``VALUE``/``DATA``): the bank and the host accessors
        present the field as the register itself (``bank.threshold.data``, ``regs.threshold.read()``)."""
        return len(self.fields) == 1 and self.fields[0].name in ("VALUE", "DATA")

    @property
    def field_mask(self) -> int:
        """Bits some field covers."""
        return sum(f.mask for f in self.fields)

    @property
    def w1c_mask(self) -> int:
        """Bits that writing 1 clears (every sticky flag of the register)."""
        return sum(f.mask for f in self.fields if f.access is W1C)

    @property
    def checked(self) -> bool:
        """Writes to this register are checked as a whole and refused (``ERRORS.BAD_VALUE``) when they do not
        fit: registers holding RW storage.  W1C-only registers take any value (writing all ones clears all).  A
        register the build lacks (:attr:`refuses`) is checked and refuses everything."""
        return self.refuses or any(f.access is RW for f in self.fields)

    def accepts(self, value: int) -> bool:
        """Whether the bank takes a write of ``value`` (see the module doc); what the C register model mirrors."""
        if not self.checked:
            return True
        if self.refuses:
            return False
        if value & ~self.field_mask & 0xFFFFFFFF:
            return False
        return all(f.accepts(f.extract(value)) for f in self.fields if f.writable)

    @property
    def readable(self) -> bool:
        return any(f.access not in (PULSE, WO) for f in self.fields)

    @property
    def writable(self) -> bool:
        return any(f.writable for f in self.fields)

    def __repr__(self) -> str:
        return f"<Register {self.name} @0x{self.offset:03x}>"


@dataclass(frozen=True)
class ResultsArea:
    """A read-only part of the results space: one axis of one measurement window, two 16-bit positions per
    32-bit word, indexed by frame column (``COLS``) or frame row (``ROWS``).

    Word ``i`` holds the positions of frame column/row ``2i`` (bits 15:0) and ``2i+1`` (bits 31:16); of a
    window ``[x0, x1) x [y0, y1)`` the columns ``x0..x1-1`` (rows ``y0..y1-1``) are its results, the rest of the
    area is not written by that frame.
    """

    name: str
    offset: int  # byte offset
    words: int  # mapped words; reads beyond are unmapped
    entries: int  # positions it holds (the build's largest width or height)
    window: int  # measurement window number
    axis: str  # "COLS" or "ROWS"
    size: int  # bytes the area reserves in the address space (a power of two)
    doc: str

    @property
    def attr(self) -> str:
        return self.name.lower()


@dataclass(frozen=True)
class BuildParams:
    """What a bitstream was elaborated for: everything the register map depends on."""

    geometry: spec.Geometry = spec.DEFAULT_GEOMETRY
    taps: int = spec.MAX_TAPS
    windows: int = spec.DEFAULT_WINDOWS
    camera: bool = False  # a camera input (DVP, SCCB master, laser strobe) beside the PIXEL port
    background: bool = False  # the pipeline's background store (camera builds up to spec.BACKGROUND_MAX_PIXELS)
    packets: bool = False  # a results-packet output (the ULX3S's serial link)

    def __post_init__(self) -> None:
        if not (spec.MIN_TAPS <= self.taps <= spec.MAX_TAPS and self.taps % 2):
            raise ValueError(f"taps must be odd in {spec.MIN_TAPS}..{spec.MAX_TAPS}, got {self.taps!r}")
        if not 1 <= self.windows <= spec.MAX_WINDOWS:
            raise ValueError(f"windows must be 1..{spec.MAX_WINDOWS}, got {self.windows!r}")
        if (self.background or self.packets) and not self.camera:
            raise ValueError("a background store and a packet output come with a camera input")
        if self.background and self.geometry.max_width * self.geometry.max_height > spec.BACKGROUND_MAX_PIXELS:
            raise ValueError(f"a background store holds frames up to {spec.BACKGROUND_MAX_PIXELS} pixels, not "
                             f"{self.geometry}")


def _pow2(n: int) -> int:
    return 1 << max(0, (n - 1).bit_length())


@dataclass(frozen=True)
class ResultsSpace:
    """Where the results of a build sit on the bus, the same rule for Python, C and the SoC's decoder.

    Every window has two areas of ``area_bytes`` each (a power of two that holds the larger of its columns
    and its rows), columns first; window ``n`` starts at ``base + n * 2 * area_bytes``.  The space is
    ``size`` bytes (a power of two), aligned to its size and above the register block, so the decoder
    compares high address bits only; the SoC's whole address space is ``addr_bytes = base + size``.
    """

    max_width: int
    max_height: int
    windows: int

    @property
    def col_words(self) -> int:
        return (self.max_width + 1) // 2

    @property
    def row_words(self) -> int:
        return (self.max_height + 1) // 2

    @property
    def area_bytes(self) -> int:
        return _pow2(4 * max(self.col_words, self.row_words))

    @property
    def size(self) -> int:
        return _pow2(self.windows * 2 * self.area_bytes)

    @property
    def base(self) -> int:
        return max(CSR_BYTES, self.size)

    @property
    def addr_bytes(self) -> int:
        return self.base + self.size

    def offset(self, window: int, axis: str) -> int:
        """Byte offset of one window's ``COLS`` or ``ROWS`` area."""
        return self.base + 2 * self.area_bytes * window + (self.area_bytes if axis == "ROWS" else 0)


class RegisterMap:
    """The registers, results areas and constants of one build (:func:`for_build`); registers and areas by
    attribute (``REGMAP.ctrl``, ``REGMAP.win0_cols``) or by name."""

    def __init__(self, registers: tuple[Register, ...], areas: tuple[ResultsArea, ...],
                 constants: dict[str, int], build: BuildParams, space: ResultsSpace) -> None:
        self.registers = tuple(registers)
        self.areas = tuple(areas)
        self.constants = dict(constants)
        self.build = build
        self.space = space
        self._by_attr = {r.attr: r for r in self.registers} | {a.attr: a for a in self.areas}

    @property
    def addr_bytes(self) -> int:
        """Bytes of the SoC's address space; every address at or above it is a bus error."""
        return self.space.addr_bytes

    @property
    def geometry(self) -> spec.Geometry:
        return self.build.geometry

    def __getattr__(self, attr: str) -> Register | ResultsArea:
        try:
            return self.__dict__["_by_attr"][attr]
        except KeyError:
            raise AttributeError(f"the register map has no register or results area {attr!r}") from None

    def __getitem__(self, name: str) -> Register:
        for r in self.registers:
            if r.name == name:
                return r
        raise KeyError(name)

    def __iter__(self) -> Iterator[Register]:
        return iter(self.registers)

    def area(self, window: int, axis: str) -> ResultsArea:
        """The results area of one window's ``COLS`` or ``ROWS``."""
        for a in self.areas:
            if a.window == window and a.axis == axis:
                return a
        raise KeyError(f"this build has no results area {axis} for window {window}")

    def window_registers(self, n: int) -> tuple[Register, Register, Register]:
        """WINn_X, WINn_Y, WINn_AXIS."""
        return self[f"WIN{n}_X"], self[f"WIN{n}_Y"], self[f"WIN{n}_AXIS"]

    def addr(self, name: str) -> int:
        try:
            return self[name].offset
        except KeyError:
            return getattr(self, name.lower()).offset

    def at(self, offset: int) -> Register | ResultsArea | None:
        """The register at a byte offset, or the results area that holds it, or None (unmapped)."""
        for r in self.registers:
            if r.offset == offset:
                return r
        for a in self.areas:
            if a.offset <= offset < a.offset + 4 * a.words:
                return a
        return None

    def validate(self) -> None:
        """Offsets aligned and unique, fields inside 32 bits and not overlapping, reset values in range."""
        seen: dict[int, str] = {}
        for r in self.registers:
            _check(r.offset % 4 == 0, f"{r.name} offset not word aligned")
            _check(r.offset < CSR_BYTES, f"{r.name} outside the CSR region")
            _check(r.offset not in seen, f"{r.name} overlaps {seen.get(r.offset)}")
            _check(r.attr not in ("bus", "busy", "busy_write", "bad_value", "unmapped"),
                   f"{r.name} collides with a bank port")
            seen[r.offset] = r.name
            used = 0
            for f in r.fields:
                _check(0 <= f.lsb and f.lsb + f.width <= 32, f"{r.name}.{f.name} outside 32 bits")
                _check(not used & f.mask, f"{r.name}.{f.name} overlaps another field")
                _check(f.attr != "any", f"{r.name}.{f.name}: 'any' is the bank's OR of a W1C register")
                used |= f.mask
                if f.reset is not None:
                    _check(0 <= f.reset <= f.max, f"{r.name}.{f.name} reset {f.reset} does not fit")
                _check(0 <= f.limit <= f.max, f"{r.name}.{f.name} limit {f.limit} does not fit")
                if f.access is WO:
                    _check(len(r.fields) == 1, "a WO data port is a register of its own")
                if f.access in (PULSE,):
                    _check(f.width == 1, f"{r.name}.{f.name}: a strobe is one bit")
        end = self.space.base
        for a in sorted(self.areas, key=lambda a: a.offset):
            _check(a.offset >= end and a.offset % a.size == 0, f"results area {a.name} misplaced")
            _check(a.words * 2 >= a.entries and 4 * a.words <= a.size, f"results area {a.name} too small")
            end = a.offset + a.size
        _check(end <= self.addr_bytes, "results areas outside the address space")

    def as_dict(self) -> dict:
        """The machine-readable map (``firmware/include/plazer_regs.json``; schema in docs/registers.md)."""
        g = self.geometry
        return {
            "schema": "plazer-regmap/2",
            "spec_version": f"{spec.SPEC_VERSION_MAJOR}.{spec.SPEC_VERSION_MINOR}",
            "build": {"max_width": g.max_width, "max_height": g.max_height, "taps": self.build.taps,
                      "windows": self.build.windows, "pos_frac_bits": g.pos_frac_bits},
            "bus": {"data_width": 32, "addressing": "byte", "addr_bytes": self.addr_bytes, "csr_bytes": CSR_BYTES,
                    "unmapped_value": UNMAPPED_VALUE},
            "results": {"base": self.space.base, "size": self.space.size, "area_bytes": self.space.area_bytes},
            "constants": dict(self.constants),
            "registers": [
                {
                    "name": r.name,
                    "addr": r.offset,
                    "access": r.access,
                    "reset": r.reset,
                    "w1c_mask": r.w1c_mask,
                    "checked": r.checked,
                    "refuses": r.refuses,
                    "doc": r.doc,
                    "fields": [
                        {
                            "name": f.name,
                            "lsb": f.lsb,
                            "width": f.width,
                            "mask": f.mask,
                            "access": f.access.value,
                            "reset": f.reset,
                            "limit": f.limit,
                            "locked": f.locked,
                            "enum": f.values,
                            "doc": f.doc,
                        }
                        for f in r.fields
                    ],
                }
                for r in self.registers
            ],
            "areas": [
                {"name": a.name, "addr": a.offset, "words": a.words, "entries": a.entries, "window": a.window,
                 "axis": a.axis, "size": a.size, "doc": a.doc}
                for a in self.areas
            ],
        }


def _check(ok: bool, why: str) -> None:
    if not ok:
        raise ValueError(f"register map: {why}")


# ----------------------------------------------------------------------------------------------------------------
# Constants of the map

ID_MAGIC = 0x504C5A52  # ASCII "PLZR": a bus that reads this talks to a PLazeR SoC
UNMAPPED_VALUE = 0xBADADD55  # what a read of an unmapped address returns (and ERRORS.UNMAPPED is set)
FIFO_DEPTH = 512  # pixel FIFO depth in 32-bit words (one 512 x 36 block RAM on ECP5)
CSR_BYTES = 0x800  # the register block; the results space of the build follows it (ResultsSpace)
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


# Frame size fields hold far more than any build takes, so an oversized frame is stored as written and refused
# by START's size check (ERRORS.BAD_CONFIG) against CAPS, rather than cut to something that looks valid.
FRAME_SIZE_BITS = 16
_TAPS = spec.MAX_TAPS.bit_length()  # 4
_N_COEF = spec.MAX_TAPS // 2 + 1  # 8: centre tap + one per distance
_IDENTITY = 1 << spec.DEFAULT_COEF_SHIFT  # reset kernel: centre tap only (no blur), valid for any device taps
_CW = spec.CHANNEL_WEIGHT_BITS


# ----------------------------------------------------------------------------------------------------------------
# The registers, in address order

class Id(Register, offset=0x000):
    """Fixed magic: reads 0x504C5A52 ("PLZR") on every PLazeR SoC."""

    value = Field(RO, 32, "The magic number.", reset=ID_MAGIC)


class Version(Register, offset=0x004):
    """Version of plazer.spec the gateware implements; refuse a different major."""

    minor = Field(RO, 8, "spec.SPEC_VERSION_MINOR", reset=spec.SPEC_VERSION_MINOR)
    major = Field(RO, 8, "spec.SPEC_VERSION_MAJOR", reset=spec.SPEC_VERSION_MAJOR)


_FRAME_BITS = spec.MAX_FRAME.bit_length()  # 13: holds 4096 itself


class Caps(Register, offset=0x008):
    """The largest frame this bitstream was elaborated for (its geometry)."""

    max_width = Field(RO, _FRAME_BITS, "Largest FRAME_WIDTH accepted.")
    max_height = Field(RO, _FRAME_BITS, "Largest FRAME_HEIGHT accepted.", at=16)


class FifoDepth(Register, offset=0x00C):
    """Pixel FIFO depth in words (a write to a full FIFO overflows)."""

    value = Field(RO, 16, "Depth in 32-bit words.")


class Ctrl(Register, offset=0x010):
    """Control: strobes, interrupt enable, modes."""

    start = Field(PULSE, 1, "Arm one frame: latch FRAME_*, expect pixel_words(W,H) words, set BUSY.")
    abort = Field(PULSE, 1, "Drop the current frame, flush the FIFO, clear BUSY.")
    soft_reset = Field(PULSE, 1, "Reset the whole SoC (all registers to reset values) in one cycle.")
    irq_en = Field(RW, 1, "Drive the IRQ line while STATUS.DONE or any ERRORS bit is set.", at=8)
    weight_mode = Field(RW, spec.WeightMode, "Per-pixel weight (spec.WeightMode).", at=16,
                        reset=spec.WeightMode.SUBPIXEL, locked=True)
    segment_mode = Field(RW, spec.SegmentMode, "Which lit pixels count (spec.SegmentMode).",
                         reset=spec.SegmentMode.STRONGEST, locked=True)


class Status(Register, offset=0x014):
    """Status; DONE is the frame-complete event."""

    busy = Field(RO, 1, "A frame is armed or being processed.")
    done = Field(W1C, 1, "A frame's results were committed to the windows (also cleared by START).")
    error = Field(RO, 1, "Any ERRORS bit is set.")
    irq = Field(RO, 1, "State of the IRQ line.")


class Errors(Register, offset=0x018):
    """Sticky error flags; write 1 to clear. Every bad bus input lands here."""

    unmapped = Field(W1C, 1, "Access to an unmapped address (reads return 0xBADADD55).")
    busy_write = Field(W1C, 1, "A configuration write while BUSY was ignored.")
    start_busy = Field(W1C, 1, "START while BUSY was ignored.")
    bad_config = Field(W1C, 1, "START refused: FRAME_WIDTH/HEIGHT is 0 or above CAPS (unconfigured or too large).")
    pixel_idle = Field(W1C, 1, "Pixel word with no frame armed, or beyond the frame's words: dropped.")
    fifo_overflow = Field(W1C, 1, "Pixel word written to a full FIFO: dropped and the frame aborted.")
    framing = Field(W1C, 1, "The pipeline flagged a framing error (details in PIPE_ERRORS).")
    bad_value = Field(W1C, 1, "A write did not fit its register's fields (too wide, above a limit, no such mode):"
                              " refused, nothing changed.")
    camera = Field(W1C, 1, "The camera input flagged an error (details in CAMERA_STATUS).")


def _pipe_errors() -> type:
    """PIPE_ERRORS: one flag per entry of spec.FRAMING_ERRORS (the pipeline's ErrorLayout), in its order."""

    def body(ns: dict) -> None:
        ns["__doc__"] = "The pipeline's own sticky framing flags (cleared with ERRORS.FRAMING)."
        for name, doc in spec.FRAMING_ERRORS.items():
            ns[name] = Field(RO, 1, doc)

    return types.new_class("PipeErrors", (Register,), {"offset": 0x01C}, body)


PipeErrors = _pipe_errors()


class FrameWidth(Register, offset=0x020):
    """Frame width in pixels (1..CAPS.MAX_WIDTH; START refuses anything else)."""

    value = Field(RW, FRAME_SIZE_BITS, "Width; 0 after reset so START refuses an unconfigured SoC.", locked=True)


class FrameHeight(Register, offset=0x024):
    """Frame height in pixels (1..CAPS.MAX_HEIGHT; START refuses anything else)."""

    value = Field(RW, FRAME_SIZE_BITS, "Height; 0 after reset.", locked=True)


class Threshold(Register, offset=0x028):
    """Weight threshold on the blurred intensity."""

    value = Field(RW, spec.THRESHOLD_BITS, "Threshold t.", reset=spec.DEFAULT_THRESHOLD, locked=True)


class MinWeight(Register, offset=0x02C):
    """Smallest S0 a column/row needs to report a position."""

    value = Field(RW, spec.DEFAULT_GEOMETRY.min_weight_bits, "Minimum weight.",
                  reset=spec.DEFAULT_MIN_WEIGHT, locked=True)


def _min_weight_register(geometry: spec.Geometry) -> Register:
    """MIN_WEIGHT of one build: the same register, refusing (``ERRORS.BAD_VALUE``) a value above what the
    build's sums can reach, so a small build never cuts a value its narrower pipeline field cannot hold."""
    if geometry == spec.DEFAULT_GEOMETRY:
        return _STATIC_REGISTERS[MinWeight]
    bits = MinWeight.value.width
    top = min((1 << geometry.min_weight_bits) - 1, (1 << bits) - 1)

    def body(ns: dict) -> None:
        ns["__doc__"] = MinWeight.__doc__
        ns["value"] = Field(RW, bits, f"Minimum weight (at most {top} in this build).",
                            reset=spec.DEFAULT_MIN_WEIGHT, limit=top, locked=True)

    return types.new_class("MinWeight", (Register,), {"offset": MinWeight.offset, "name": "MIN_WEIGHT",
                                                       "per_build": True}, body)()


class ChannelWeights(Register, offset=0x030):
    """Intensity = (R*wr + G*wg + B*wb) >> 8, each weight 0..256."""

    r = Field(RW, _CW, "Red weight.", reset=spec.DEFAULT_CHANNEL_WEIGHTS[0], limit=spec.CHANNEL_WEIGHT_MAX,
              locked=True)
    g = Field(RW, _CW, "Green weight.", reset=spec.DEFAULT_CHANNEL_WEIGHTS[1], limit=spec.CHANNEL_WEIGHT_MAX,
              at=10, locked=True)
    b = Field(RW, _CW, "Blue weight.", reset=spec.DEFAULT_CHANNEL_WEIGHTS[2], limit=spec.CHANNEL_WEIGHT_MAX,
              at=20, locked=True)


class CoefShift(Register, offset=0x034):
    """Normalisation shift of both blur passes."""

    value = Field(RW, spec.SHIFT_BITS, "Shift.", reset=spec.DEFAULT_COEF_SHIFT, locked=True)


def _coef(d: int) -> Register:
    """COEF0..COEF7: one declaration per distance, made in a loop because they differ only in offset."""

    def body(ns: dict) -> None:
        ns["__doc__"] = (f"Kernel coefficient at distance {d} from the centre{' (the centre tap)' if d == 0 else ''}"
                         " (unused when d > CAPS.TAPS/2).")
        ns["value"] = Field(RW, spec.COEF_BITS, "Coefficient.", reset=_IDENTITY if d == 0 else 0, locked=True)

    return types.new_class(f"Coef{d}", (Register,), {"offset": 0x040 + 4 * d, "name": f"COEF{d}"}, body)


_COEFS = tuple(_coef(d) for d in range(_N_COEF))


class FrameCount(Register, offset=0x060):
    """Frames whose results were committed since reset."""

    value = Field(RO, 32, "Count (wraps).")


class Cycles(Register, offset=0x064):
    """Clock cycles from START to DONE of the last frame (counts live while BUSY)."""

    value = Field(RO, 32, "Cycles.")


class StallCycles(Register, offset=0x068):
    """Cycles of CYCLES in which the pipeline wanted a pixel the bus had not delivered."""

    value = Field(RO, 32, "Stall cycles.")


class FifoLevel(Register, offset=0x06C):
    """Words waiting in the pixel FIFO; free space = FIFO_DEPTH - FIFO_LEVEL."""

    value = Field(RO, 16, "Level.")


class PipeCaps(Register, offset=0x070):
    """The rest of what this bitstream was elaborated for: kernel taps, measurement windows, position format."""

    taps = Field(RO, _TAPS, "Kernel taps K (odd); COEF0..COEF(K/2) are used.")
    windows = Field(RO, spec.MAX_WINDOWS.bit_length(), "Measurement windows N: WIN0..WIN(N-1) exist.", at=8)
    pos_frac_bits = Field(RO, 4, "Fraction bits of every position (6: Q10.6, 5: Q11.5, 4: Q12.4).", at=16)
    camera = Field(RO, 1, "A camera input: the CAMERA_* and SCCB_* registers exist.", at=24)
    background = Field(RO, 1, "A background store: CAMERA_CTRL.LASER = ALTERNATE subtracts each unlit frame.")
    packets = Field(RO, 1, "A results-packet output: CAMERA_CTRL.STREAM sends every camera frame's results.")


class Pixel(Register, offset=0x080):
    """Pixel input port: RGB888 byte stream packed 4 bytes per word, little-endian."""

    data = Field(WO, 32, "Bytes 4k..4k+3 of the frame's R,G,B,R,G,B... stream (last word zero padded).")


_STATIC = (
    Id, Version, Caps, FifoDepth, Ctrl, Status, Errors, PipeErrors, FrameWidth, FrameHeight, Threshold,
    MinWeight, ChannelWeights, CoefShift, *_COEFS, FrameCount, Cycles, StallCycles, FifoLevel, PipeCaps, Pixel,
)
_STATIC_REGISTERS = {cls: cls() for cls in _STATIC}  # one instance each, shared by every build's map

WINDOW_BASE = 0x100  # WIN0_X; window n's registers are WINDOW_STRIDE bytes further on
WINDOW_STRIDE = 0x10


def _field_if(present: bool, access: Access, shape: int | type, doc: str, **kw: object) -> Field:
    """A field of a register the build has, or (``present`` false) the same bits as a constant 0 that no
    write reaches: the register of a window or an input the build lacks (its register ``refuses``)."""
    if present:
        return Field(access, shape, doc, **kw)
    width = shape if isinstance(shape, int) else shape.as_shape().width
    return Field(RO, width, doc, reset=0, at=kw.get("at"))


def _window_registers(n: int, geometry: spec.Geometry, present: bool) -> tuple[Register, ...]:
    """WINn_X, WINn_Y, WINn_AXIS of one build: storage when the build has window ``n``, else registers
    that read 0 and refuse every write (``ERRORS.BAD_VALUE``), so a host that writes a window the bitstream
    lacks hears of it.  X1 = 0 (Y1 = 0) stands for FRAME_WIDTH (FRAME_HEIGHT): the window reaches the frame's
    edge whatever its size, so window 0's reset value (0..0, BOTH) is the whole frame, as before windows
    existed; the other windows reset to OFF."""
    whole = n == 0
    base = WINDOW_BASE + WINDOW_STRIDE * n

    def coord(doc: str, limit: int, at: int | None = None) -> Field:
        return _field_if(present, RW, _FRAME_BITS, doc, limit=limit, at=at, locked=True)

    w, h = geometry.max_width, geometry.max_height
    absent = "" if present else " This build has no such window: reads 0, every write is refused."

    def x_body(ns: dict) -> None:
        ns["__doc__"] = f"Window {n}: columns x0..x1-1 of the frame (half-open, x1 <= FRAME_WIDTH).{absent}"
        ns["x0"] = coord("First column.", w - 1)
        ns["x1"] = coord("One past the last column; 0: FRAME_WIDTH (to the frame's right edge).", w, at=16)

    def y_body(ns: dict) -> None:
        ns["__doc__"] = f"Window {n}: rows y0..y1-1 of the frame (half-open, y1 <= FRAME_HEIGHT).{absent}"
        ns["y0"] = coord("First row.", h - 1)
        ns["y1"] = coord("One past the last row; 0: FRAME_HEIGHT (to the frame's bottom edge).", h, at=16)

    def axis_body(ns: dict) -> None:
        ns["__doc__"] = (f"Window {n}: which results it gives (COLS: one position per column, a horizontal "
                         f"line; ROWS: one per row, a vertical line).{absent}")
        ns["axis"] = _field_if(present, RW, spec.WindowAxis, "Axis (spec.WindowAxis).",
                               reset=spec.WindowAxis.BOTH if whole else spec.WindowAxis.OFF, locked=True)

    kw = {"refuses": not present, "per_build": True}
    return (
        types.new_class(f"Win{n}X", (Register,), {"offset": base, "name": f"WIN{n}_X", **kw}, x_body)(),
        types.new_class(f"Win{n}Y", (Register,), {"offset": base + 4, "name": f"WIN{n}_Y", **kw}, y_body)(),
        types.new_class(f"Win{n}Axis", (Register,), {"offset": base + 8, "name": f"WIN{n}_AXIS", **kw}, axis_body)(),
    )


CAMERA_BASE = 0x090  # CAMERA_CTRL; the camera input's and the SCCB master's registers follow it


def _camera_registers(build: BuildParams) -> tuple[Register, ...]:
    """The camera input's registers: storage and hardware values in a camera build, else registers that
    read 0 and refuse every write (as a window the build lacks), so a host asking a camera-less bitstream
    for a camera hears of it."""
    present = build.camera
    absent = "" if present else " This build has no camera input: reads 0, every write is refused."

    def field(access: Access, shape: int | type, doc: str, **kw: object) -> Field:
        return _field_if(present, access, shape, doc, **kw)

    def register(name: str, offset: int, doc: str, fields: dict[str, Field]) -> Register:
        def body(ns: dict) -> None:
            ns["__doc__"] = doc + absent
            ns.update(fields)

        cls = "".join(w.capitalize() for w in name.split("_"))
        return types.new_class(cls, (Register,), {"offset": offset, "name": name, "refuses": not present,
                                                   "per_build": True}, body)()

    return (
        register("CAMERA_CTRL", CAMERA_BASE, "Camera input: frame source, sensor pixel format, laser, streaming.", {
            "source": field(RW, spec.FrameSource, "Where the pipeline's frames come from (spec.FrameSource); "
                            "refused while a host frame is BUSY; a change drops the frame in the pipeline.",
                            locked=True),
            "format": field(RW, PixelFormat, "The sensor's pixel format (plazer.pixelformat.PixelFormat), taken at "
                            "each frame's first pixel.", at=4),
            "swap": field(RW, 1, "The sensor sends each pixel's bytes in the other order."),
            "laser": field(RW, spec.LaserMode, "Laser strobe (spec.LaserMode), switched at the next VSYNC.", at=8,
                           reset=spec.LaserMode.ON),
            "stream": field(RW, 1, "Send every camera frame's results as a packet (plazer.packets) on the "
                            "packet output; builds without one (PIPE_CAPS.PACKETS = 0) refuse 1.", at=12,
                            limit=1 if build.packets else 0),
        }),
        register("CAMERA_STATUS", CAMERA_BASE + 0x04, "Camera input's sticky errors (cleared with ERRORS.CAMERA).", {
            "size_mismatch": field(RO, 1, "A sensor frame was not FRAME_WIDTH x FRAME_HEIGHT (its results are "
                                   "flagged; capture resynchronises at the next VSYNC)."),
            "overflow": field(RO, 1, "The camera FIFO overflowed (the pipeline stalled): frames were dropped."),
        }),
        register("CAMERA_SIZE", CAMERA_BASE + 0x08, "The sensor's latest complete frame as measured.", {
            "width": field(RO, 16, "Pixels in its first line."),
            "height": field(RO, 16, "Lines.", at=16),
        }),
        register("CAMERA_PERIOD", CAMERA_BASE + 0x0C, "Pipeline clocks between the sensor's last two VSYNCs.", {
            "value": field(RO, 32, "Clocks (frames/s = clock / this)."),
        }),
        register("CAMERA_FRAMES", CAMERA_BASE + 0x10, "Camera frames the pipeline took since reset.", {
            "value": field(RO, 32, "Count (wraps)."),
        }),
        register("CAMERA_DROPPED", CAMERA_BASE + 0x14, "Camera frames lost since reset (source HOST, pipeline "
                 "or link busy, FIFO overflow).", {
            "value": field(RO, 32, "Count (wraps)."),
        }),
        register("SCCB_DEVICE", CAMERA_BASE + 0x18, "The sensor on the SCCB (its configuration bus).", {
            "address": field(RW, 7, "7-bit device address (OV7670 0x21, OV5640 0x3C)."),
            "wide": field(RW, 1, "16-bit register addresses (OV5640), sent high byte first.", at=8),
        }),
        register("SCCB_CMD", CAMERA_BASE + 0x1C, "One sensor register access: write REG, DATA, OP and GO in one "
                 "word; SCCB_STATUS.BUSY until it is done (a GO while BUSY is ignored).", {
            "reg": field(RW, 16, "Register address."),
            "data": field(RW, 8, "Value to write (ignored by a read).", at=16),
            "op": field(RW, spec.SCCBOp, "Write DATA to the register, or read it (spec.SCCBOp).", at=24),
            "go": field(PULSE, 1, "Start the access.", at=31),
        }),
        register("SCCB_STATUS", CAMERA_BASE + 0x20, "The last SCCB access.", {
            "busy": field(RO, 1, "An access is under way."),
            "nack": field(RO, 1, "Nobody answered it (no sensor, no power or XCLK, wrong address)."),
            "data": field(RO, 8, "The value it read.", at=8),
        }),
    )


def _areas(space: ResultsSpace) -> tuple[ResultsArea, ...]:
    areas = []
    for n in range(space.windows):
        for axis, words, entries, what in (("COLS", space.col_words, space.max_width, "column"),
                                           ("ROWS", space.row_words, space.max_height, "row")):
            areas.append(ResultsArea(
                f"WIN{n}_{axis}", space.offset(n, axis), words, entries, n, axis, space.area_bytes,
                f"Window {n}'s {what} positions of the last committed frame, by frame {what}: word i = "
                f"pos[2i] | pos[2i+1] << 16 (PIPE_CAPS.POS_FRAC_BITS fraction bits, 0xFFFF none)."))
    return tuple(areas)


@functools.lru_cache(maxsize=32)
def for_build(geometry: spec.Geometry = spec.DEFAULT_GEOMETRY, taps: int = spec.MAX_TAPS,
              windows: int = spec.DEFAULT_WINDOWS, *, camera: bool = False, background: bool = False,
              packets: bool = False) -> RegisterMap:
    """The register map of a bitstream elaborated for ``geometry``, ``taps`` and ``windows``.

    The registers are the same for every build but the per-window ones (which windows exist, their limits
    and reset values); the results space is sized from the build.  What a bitstream was built for is in
    CAPS and PIPE_CAPS, so a host reads those and asks for the same map (:meth:`plazer.device.Device.probe`).
    """
    build = BuildParams(geometry, taps, windows, camera, background, packets)
    space = ResultsSpace(geometry.max_width, geometry.max_height, windows)
    win_regs = tuple(r for n in range(spec.MAX_WINDOWS) for r in _window_registers(n, geometry, n < windows))
    static = (_min_weight_register(geometry) if isinstance(r, MinWeight) else r for r in _STATIC_REGISTERS.values())
    registers = tuple(sorted((*static, *win_regs, *_camera_registers(build)), key=lambda r: r.offset))
    rm = RegisterMap(
        registers=registers,
        areas=_areas(space),
        constants={
            "ID_MAGIC": ID_MAGIC,
            "UNMAPPED_VALUE": UNMAPPED_VALUE,
            "ADDR_BYTES": space.addr_bytes,
            "CSR_BYTES": CSR_BYTES,
            "RESULTS_BASE": space.base,
            "RESULTS_AREA_BYTES": space.area_bytes,
            "FIFO_DEPTH": FIFO_DEPTH,
            "PIXEL_BYTES": PIXEL_BYTES,
            "SPEC_VERSION_MAJOR": spec.SPEC_VERSION_MAJOR,
            "SPEC_VERSION_MINOR": spec.SPEC_VERSION_MINOR,
            "MAX_FRAME": spec.MAX_FRAME,
            "MAX_WINDOWS": spec.MAX_WINDOWS,
            "MAX_WIDTH": geometry.max_width,
            "MAX_HEIGHT": geometry.max_height,
            "WINDOWS": windows,
            "TAPS": taps,
            "MIN_TAPS": spec.MIN_TAPS,
            "MAX_TAPS": spec.MAX_TAPS,
            "KERNEL_SHIFT_MIN": spec.KERNEL_SHIFT_MIN,
            "KERNEL_SHIFT_MAX": spec.KERNEL_SHIFT_MAX,
            "N_COEF": _N_COEF,
            "POS_NO_RETURN": spec.POS_NO_RETURN,
            "POS_FRAC_BITS": geometry.pos_frac_bits,
            "WINDOW_BASE": WINDOW_BASE,
            "WINDOW_STRIDE": WINDOW_STRIDE,
        },
        build=build,
        space=space,
    )
    rm.validate()
    return rm


#: The default build's map (640x480, 15 taps, two windows): what the checked-in header, JSON and docs show.
REGMAP = for_build()
#: The default build's address space; a transport that does not know its build checks against this.
ADDR_BYTES = REGMAP.addr_bytes
for _cls in _DECLARED:  # a declaration left out of _STATIC would silently be no register at all
    _check(_cls.per_build or _cls in _STATIC_REGISTERS, f"{_cls.name} is declared but not in the map")

#: COEF0..COEF7 in distance order (the kernel's taps from the centre out), for code that loops over them.
COEFS: tuple[Register, ...] = tuple(REGMAP[cls.name] for cls in _COEFS)
_check(all(c.offset == COEFS[0].offset + 4 * d for d, c in enumerate(COEFS)), "COEF0..COEF7 one word apart")
_check(len(COEFS) == REGMAP.constants["N_COEF"], "N_COEF is the number of COEF registers")
