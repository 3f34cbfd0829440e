"""Streaming results packets: the format the device sends, unasked, for every finished frame in live mode.

Declared once here, next to :mod:`plazer.protocol` whose CRC it reuses, so the gateware serialiser and the host
reader are built from the same tables.  The byte-exact description is in ``docs/boards.md`` ("Results
packets").  One packet on the wire::

    MAGIC(2)  HEADER(18)  WINDOW_HEADER(10) x windows  HCRC(2)  POSITIONS(2 x n)  PCRC(2)

- ``MAGIC`` is ``D5 4C``; neither byte is a UART bridge SYNC byte, so a reader of the shared device-to-host
  stream can tell a packet from a register reply by its first byte.
- ``HEADER`` (little-endian): version, number of windows, position fraction bits, flags (:data:`FLAGS`), frame errors,
  frame number, timestamp in pipeline clocks at the frame's first result.
- ``WINDOW_HEADER`` per window that is on, in window order: window index, axis (1 columns, 2 rows, 3 both),
  ``x0, y0, x1, y1`` (the half-open rectangle).  Its positions are the window's columns ``x0..x1-1`` (if the
  axis has columns) then its rows ``y0..y1-1`` (if it has rows), 16-bit little-endian each.
- ``HCRC`` is the bridge's CRC-16/CCITT-FALSE over every byte after ``MAGIC`` up to it; ``PCRC`` the same
  CRC over the positions alone.  Both go most significant byte first, so the CRC over the covered bytes and
  their CRC is 0.

Why two CRCs: the header says how long the packet is.  Checking it before trusting that length means a
corrupt length never makes the reader wait for (and swallow) thousands of bytes of good packets; the
header is at most 62 bytes, so a false ``MAGIC`` in noise costs at most that much look-ahead.
"""

from __future__ import annotations

import binascii
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from plazer.protocol import CRC_INIT
from plazer.spec import FRAMING_ERRORS

FRAMING_ERROR_NAMES = tuple(FRAMING_ERRORS)

MAGIC = b"\xd5\x4c"
PACKET_VERSION = 1
MAX_PACKET_WINDOWS = 4  # the most window units any build has
MAX_EXTENT = 4096  # the largest frame side any build supports: bounds every rectangle coordinate
FRAC_BITS_RANGE = range(4, 7)  # Q12.4 .. Q10.6
FRAME_MODULUS = 1 << 32  # the frame number wraps here
#: The header's error bits, bit 0 first: the pipeline's framing errors, then the camera input's.
ERROR_BITS: tuple[str, ...] = (*FRAMING_ERROR_NAMES, "camera_size_mismatch", "camera_overflow")

#: The header's flag bits: the laser was on during the frame; its intensity had the stored laser-off frame
#: subtracted (a background store in alternate laser mode).  Bits not named here are never set.
FLAG_LASER_LIT = 1 << 0
FLAG_BACKGROUND_SUBTRACTED = 1 << 1
FLAGS = {"laser_lit": FLAG_LASER_LIT, "background_subtracted": FLAG_BACKGROUND_SUBTRACTED}
_KNOWN_FLAGS = FLAG_LASER_LIT | FLAG_BACKGROUND_SUBTRACTED

# (name, bytes) in wire order; the struct formats and the gateware serialiser are both made from these.
HEADER_FIELDS: tuple[tuple[str, int], ...] = (
    ("version", 1), ("windows", 1), ("frac_bits", 1), ("flags", 1),
    ("errors", 2), ("frame", 4), ("timestamp", 8),
)
WINDOW_FIELDS: tuple[tuple[str, int], ...] = (
    ("index", 1), ("axis", 1), ("x0", 2), ("y0", 2), ("x1", 2), ("y1", 2),
)
_FORMAT = {1: "B", 2: "H", 4: "I", 8: "Q"}
HEADER = struct.Struct("<" + "".join(_FORMAT[n] for _, n in HEADER_FIELDS))
WINDOW_HEADER = struct.Struct("<" + "".join(_FORMAT[n] for _, n in WINDOW_FIELDS))
CRC_BYTES = 2
AXIS_COLS = 1
AXIS_ROWS = 2


def crc16(data: bytes) -> int:
    """The bridge's CRC-16/CCITT-FALSE (:func:`plazer.protocol.crc16`), computed by ``binascii.crc_hqx``
    (the same polynomial, MSB first, no final XOR), which runs in C: a packet is checked in microseconds."""
    return binascii.crc_hqx(data, CRC_INIT)


def header_bytes(windows: int) -> int:
    """Bytes from ``MAGIC`` through ``HCRC`` for a packet of ``windows`` windows."""
    return len(MAGIC) + HEADER.size + windows * WINDOW_HEADER.size + CRC_BYTES


MAX_HEADER_BYTES = header_bytes(MAX_PACKET_WINDOWS)


@dataclass(frozen=True, eq=False)
class WindowResult:
    """One window's positions from a packet: columns ``x0..x1-1`` and/or rows ``y0..y1-1`` (uint16)."""

    index: int
    axis: int
    x0: int
    y0: int
    x1: int
    y1: int
    columns: np.ndarray = field(repr=False)
    rows: np.ndarray = field(repr=False)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, WindowResult):
            return NotImplemented
        return (self.rect == other.rect and self.index == other.index and self.axis == other.axis
                and np.array_equal(self.columns, other.columns) and np.array_equal(self.rows, other.rows))

    __hash__ = None  # type: ignore[assignment]

    @property
    def rect(self) -> tuple[int, int, int, int]:
        return (self.x0, self.y0, self.x1, self.y1)

    @property
    def counts(self) -> tuple[int, int]:
        """(columns, rows) the header promises."""
        return (self.x1 - self.x0 if self.axis & AXIS_COLS else 0, self.y1 - self.y0 if self.axis & AXIS_ROWS else 0)


@dataclass(frozen=True, eq=True)
class ResultsPacket:
    """One frame's results as the device streams them."""

    frame: int
    timestamp: int
    errors: int
    frac_bits: int
    windows: tuple[WindowResult, ...]
    flags: int = 0

    @property
    def laser_lit(self) -> bool:
        return bool(self.flags & FLAG_LASER_LIT)

    @property
    def background_subtracted(self) -> bool:
        return bool(self.flags & FLAG_BACKGROUND_SUBTRACTED)


def window_result(index: int, axis: int, rect: tuple[int, int, int, int],
                  columns: np.ndarray | None = None, rows: np.ndarray | None = None) -> WindowResult:
    """A :class:`WindowResult` with empty arrays for the axes it lacks (and a check of their lengths)."""
    x0, y0, x1, y1 = rect
    cols = np.asarray(columns if columns is not None else [], dtype=np.uint16)
    rws = np.asarray(rows if rows is not None else [], dtype=np.uint16)
    w = WindowResult(index, axis, x0, y0, x1, y1, cols, rws)
    if (len(cols), len(rws)) != w.counts:
        raise ValueError(f"window {index}: {len(cols)} columns and {len(rws)} rows, the rectangle needs {w.counts}")
    return w


def _check_window(w: WindowResult, previous: int) -> str | None:
    """Why this window header cannot come from a device (None: it can)."""
    if not previous < w.index < MAX_PACKET_WINDOWS:
        return "window index out of order"
    if w.axis not in (1, 2, 3):
        return "bad axis"
    if not (0 <= w.x0 < w.x1 <= MAX_EXTENT and 0 <= w.y0 < w.y1 <= MAX_EXTENT):
        return "bad rectangle"
    return None


def encode_packet(packet: ResultsPacket) -> bytes:
    """The packet's bytes on the wire (the device's serialiser produces exactly these)."""
    if not 1 <= len(packet.windows) <= MAX_PACKET_WINDOWS:
        raise ValueError(f"a packet carries 1..{MAX_PACKET_WINDOWS} windows, not {len(packet.windows)}")
    if packet.flags & ~_KNOWN_FLAGS:
        raise ValueError(f"flags {packet.flags:#x} has bits no device sets")
    head = HEADER.pack(PACKET_VERSION, len(packet.windows), packet.frac_bits, packet.flags, packet.errors,
                       packet.frame % FRAME_MODULUS, packet.timestamp)
    positions = bytearray()
    previous = -1
    for w in packet.windows:
        reason = _check_window(w, previous)
        if reason is not None:
            raise ValueError(f"window {w.index}: {reason}")
        previous = w.index
        head += WINDOW_HEADER.pack(w.index, w.axis, w.x0, w.y0, w.x1, w.y1)
        positions += np.asarray(w.columns, dtype="<u2").tobytes() + np.asarray(w.rows, dtype="<u2").tobytes()
    return (MAGIC + head + struct.pack(">H", crc16(head)) + bytes(positions)
            + struct.pack(">H", crc16(bytes(positions))))


class PacketReader:
    """Incremental decoder of the device-to-host byte stream that delivers only intact packets.

    Bytes that do not start a packet are skipped.  A candidate packet (bytes starting with ``MAGIC``) is
    decoded only when its header passes every structural check and its header CRC, and its positions pass
    their CRC; any failure counts the candidate as ``corrupt`` and drops only its first byte, so a packet cut
    short never hides the good packet that follows it inside its would-be length.  ``dropped`` counts frame
    numbers missing between two good packets (frames the device sent but that never arrived intact);
    ``skipped`` counts bytes discarded.
    """

    def __init__(self) -> None:
        self.buf = bytearray()
        self.packets = 0
        self.corrupt = 0
        self.dropped = 0
        self.skipped = 0
        self.last_frame: int | None = None

    def feed(self, data: bytes) -> list[ResultsPacket]:
        """Add received bytes; return the packets they complete, in order."""
        self.buf += data
        return list(self)

    def __iter__(self) -> Iterator[ResultsPacket]:
        while True:
            p = self._next()
            if p is None:
                return
            yield p

    def flush(self) -> list[ResultsPacket]:
        """The stream ended: a candidate still waiting for bytes is a packet cut short.

        Returns the whole packets that were hidden behind it (inside its would-be length).
        """
        found: list[ResultsPacket] = []
        while self.buf:
            if self.buf.startswith(MAGIC):
                self._reject()
                found += self
            else:
                self._skip_to_magic()
                if self.buf == MAGIC[:1]:
                    self.skipped += 1
                    self.buf.clear()
        return found

    def _skip_to_magic(self) -> None:
        i = self.buf.find(MAGIC)
        if i < 0:  # keep a last byte that may be the first half of a MAGIC still arriving
            i = len(self.buf) - 1 if self.buf.endswith(MAGIC[:1]) else len(self.buf)
        if i:
            self.skipped += i
            del self.buf[:i]

    def _reject(self) -> None:
        self.corrupt += 1
        self.skipped += 1
        del self.buf[:1]

    def _next(self) -> ResultsPacket | None:
        while True:
            self._skip_to_magic()
            if len(self.buf) < len(MAGIC) + HEADER.size:
                return None
            version, nwin, frac_bits, flags, errors, frame, timestamp = HEADER.unpack_from(self.buf, len(MAGIC))
            if (version != PACKET_VERSION or not 1 <= nwin <= MAX_PACKET_WINDOWS or flags & ~_KNOWN_FLAGS
                    or frac_bits not in FRAC_BITS_RANGE):
                self._reject()
                continue
            hlen = header_bytes(nwin)
            if len(self.buf) < hlen:
                return None
            if crc16(bytes(self.buf[len(MAGIC):hlen])) != 0:
                self._reject()
                continue
            windows = []
            previous = -1
            bad = False
            for k in range(nwin):
                index, axis, x0, y0, x1, y1 = WINDOW_HEADER.unpack_from(
                    self.buf, len(MAGIC) + HEADER.size + k * WINDOW_HEADER.size)
                w = WindowResult(index, axis, x0, y0, x1, y1, np.empty(0, np.uint16), np.empty(0, np.uint16))
                if _check_window(w, previous) is not None:
                    bad = True
                    break
                previous = index
                windows.append(w)
            if bad:
                self._reject()
                continue
            n = sum(sum(w.counts) for w in windows)
            total = hlen + 2 * n + CRC_BYTES
            if len(self.buf) < total:
                return None
            if crc16(bytes(self.buf[hlen:total])) != 0:
                self._reject()
                continue
            pos = np.frombuffer(bytes(self.buf[hlen:hlen + 2 * n]), dtype="<u2").astype(np.uint16)
            del self.buf[:total]
            out = []
            at = 0
            for w in windows:
                nc, nr = w.counts
                out.append(WindowResult(w.index, w.axis, w.x0, w.y0, w.x1, w.y1,
                                        pos[at:at + nc].copy(), pos[at + nc:at + nc + nr].copy()))
                at += nc + nr
            self._count_frame(frame)
            return ResultsPacket(frame=frame, timestamp=timestamp, errors=errors, frac_bits=frac_bits,
                                 windows=tuple(out), flags=flags)

    def _count_frame(self, frame: int) -> None:
        self.packets += 1
        gap = (frame - self.last_frame - 1) % FRAME_MODULUS if self.last_frame is not None else 0
        if gap < FRAME_MODULUS // 2:  # a larger gap is the device restarting its count, not lost frames
            self.dropped += gap
        self.last_frame = frame
