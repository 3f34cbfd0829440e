"""The PLazeR UART bridge protocol: constants, CRC and frame codecs shared by the gateware and the host.

The gateware (:mod:`plazer.gateware.bridges.uart`) imports its constants from here and the host transport
(:mod:`plazer.transports.serial`) its encoder/decoder, so the two ends cannot drift apart.  The byte-exact
description for the C implementation is in ``docs/boards.md`` ("UART bridge protocol").

Request (host -> device)::

    SYNC_REQ CMD TAG COUNT ADDR0 ADDR1 ADDR2 ADDR3 [DATA: (COUNT+1) words, little-endian] CRC_HI CRC_LO

Response (device -> host)::

    SYNC_RSP STATUS TAG COUNT [DATA: (COUNT+1) words, little-endian] FLAGS CRC_HI CRC_LO

DATA is present in a response only for READ and STATUS commands whose STATUS is OK.  The CRC is
CRC-16/CCITT-FALSE over every byte after the SYNC byte, sent most significant byte first, so running the CRC
over everything after SYNC including the CRC itself leaves 0: that is the check both ends make.
"""

from __future__ import annotations

import enum
import struct
from collections.abc import Callable
from dataclasses import dataclass

SYNC_REQ = 0xA5
SYNC_RSP = 0x5A  # different from SYNC_REQ so a loop-back (echoing adapter, crossed wires) is recognised
PROTOCOL_VERSION = 1
MAX_WORDS = 256  # per frame: COUNT is one byte holding words - 1
HEADER_BYTES = 8  # SYNC CMD TAG COUNT ADDR[4]
CRC_BYTES = 2
BRIDGE_MAGIC = 0x425A4C50  # b"PLZB" as a little-endian word, first word of the STATUS reply
STATUS_WORDS = 4

CRC_POLY = 0x1021
CRC_INIT = 0xFFFF


class Cmd(enum.IntEnum):
    STATUS = 0x00  # COUNT must be 0; reply carries STATUS_WORDS words of bridge state, no bus access
    READ = 0x01  # read COUNT+1 words from ADDR, ADDR+4, ...
    WRITE = 0x02  # write COUNT+1 words to ADDR, ADDR+4, ...
    WRITE_FIXED = 0x03  # write COUNT+1 words all to ADDR (a FIFO port such as the pixel input)


class Status(enum.IntEnum):
    OK = 0x00  # frame was checked and executed
    BAD_CRC = 0x01  # the CRC did not match: nothing was executed
    BAD_COMMAND = 0x02  # unknown CMD, unaligned ADDR, or STATUS with COUNT != 0: nothing was executed
    TRUNCATED = 0x03  # the line went idle in the middle of a frame: nothing was executed
    OVERRUN = 0x04  # received bytes were lost (receive FIFO full): nothing was executed
    FRAMING = 0x05  # a byte of the frame had a bad stop bit: nothing was executed
    BAD_RANGE = 0x06  # READ/WRITE whose words ADDR .. ADDR + 4*COUNT would pass 0xFFFFFFFF: nothing was executed


FLAG_BUS_ERROR = 0x01  # in FLAGS: at least one bus access of this frame answered with an error


def crc16(data: bytes, crc: int = CRC_INIT) -> int:
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no final XOR); check("123456789")=0x29B1."""
    for b in data:
        crc ^= b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ CRC_POLY) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


def _seal(body: bytes) -> bytes:
    return body + struct.pack(">H", crc16(body))


def encode_request(cmd: int, addr: int, *, tag: int = 0, count: int = 0, data: list[int] | None = None) -> bytes:
    """One request frame.  ``count`` is words - 1 for reads; for writes it follows from ``data``."""
    if data is not None:
        if not 1 <= len(data) <= MAX_WORDS:
            raise ValueError(f"a frame carries 1..{MAX_WORDS} words, not {len(data)}")
        count = len(data) - 1
    if not 0 <= count < MAX_WORDS:
        raise ValueError(f"count {count} out of range 0..{MAX_WORDS - 1}")
    body = struct.pack("<BBBI", cmd & 0xFF, tag & 0xFF, count, addr & 0xFFFFFFFF)
    if data is not None:
        body += struct.pack(f"<{len(data)}I", *[d & 0xFFFFFFFF for d in data])
    return bytes([SYNC_REQ]) + _seal(body)


def encode_response(status: int, tag: int, count: int, data: list[int] | None = None, flags: int = 0) -> bytes:
    """A response frame as the device sends it (used by tests and by host-side self checks)."""
    body = bytes([status, tag & 0xFF, count])
    if data is not None:
        body += struct.pack(f"<{len(data)}I", *data)
    return bytes([SYNC_RSP]) + _seal(body + bytes([flags]))


def request_bytes(cmd: int, words: int) -> int:
    """Length on the wire of a request carrying/asking for ``words`` words."""
    payload = 4 * words if cmd in (Cmd.WRITE, Cmd.WRITE_FIXED) else 0
    return HEADER_BYTES + payload + CRC_BYTES


def response_bytes(cmd: int, words: int, status: int = Status.OK) -> int:
    """Length on the wire of the response to a request (4 header + data + FLAGS + 2 CRC)."""
    has_data = status == Status.OK and cmd in (Cmd.READ, Cmd.STATUS)
    n = STATUS_WORDS if cmd == Cmd.STATUS else words
    return 4 + (4 * n if has_data else 0) + 1 + CRC_BYTES


@dataclass
class Response:
    status: int
    tag: int
    count: int
    data: list[int]
    flags: int

    @property
    def bus_error(self) -> bool:
        return bool(self.flags & FLAG_BUS_ERROR)


class ResponseParser:
    """Incremental decoder of the device's byte stream that resynchronises after noise.

    The length of a response depends on the request (READ data is only present when STATUS is OK), so the
    caller says which command it expects.  Bytes before a SYNC_RSP are skipped; a candidate frame that fails
    its checks (CRC, a STATUS code that does not exist, a COUNT that does not fit the request) costs one byte:
    its SYNC is dropped and the search starts again at the next SYNC_RSP, so a stray 0x5A in front of a
    response, or a response cut short, never hides the responses behind it.  ``skipped`` counts bytes
    discarded, ``resyncs`` candidate frames rejected.
    """

    def __init__(self) -> None:
        self.buf = bytearray()
        self.skipped = 0
        self.resyncs = 0

    def feed(self, data: bytes) -> None:
        self.buf += data

    def _skip_to_sync(self) -> None:
        i = self.buf.find(SYNC_RSP)
        drop = len(self.buf) if i < 0 else i
        if drop:
            self.skipped += drop
            del self.buf[:drop]

    def drop_sync(self) -> bool:
        """Give up on the candidate frame at the head (its SYNC was noise); False if nothing was buffered."""
        self._skip_to_sync()
        if not self.buf:
            return False
        del self.buf[:1]
        self.skipped += 1
        self.resyncs += 1
        self._skip_to_sync()
        return True

    def needed(self, cmd: int, words: int) -> int:
        """How many more bytes must arrive before :meth:`next` can decide on the head candidate (0: ready)."""
        return self._needed(lambda _tag: (cmd, words))

    def next(self, cmd: int, words: int) -> Response | None:
        """The next well-formed response to ``cmd`` (any tag) in the buffer, or None until more bytes arrive."""
        return self._next(lambda _tag: (cmd, words))

    def needed_for(self, expected: dict[int, tuple[int, int]]) -> int:
        """:meth:`needed` when several frames are in flight: ``expected`` maps each TAG to ``(cmd, words)``."""
        return self._needed(expected.get)

    def next_for(self, expected: dict[int, tuple[int, int]]) -> Response | None:
        """The next well-formed response to one of the ``expected`` frames (TAG -> ``(cmd, words)``).

        A NAK is accepted with any TAG (the bridge sends TAG 0 for a frame cut before its TAG); an OK response
        with a TAG not in flight is treated as noise.
        """
        return self._next(expected.get)

    def _length(self, lookup: Callable[[int], tuple[int, int] | None]) -> tuple[int, int, int] | None:
        """``(bytes, cmd, words)`` of the head candidate (whose first 4 bytes are buffered), None if it cannot be
        a response to anything expected."""
        status, tag = self.buf[1], self.buf[2]
        if status not in _STATUS_CODES:
            return None
        exp = lookup(tag)
        if exp is None:
            if status == Status.OK:
                return None
            return response_bytes(Cmd.WRITE, 1, status), Cmd.WRITE, 1  # a NAK's length does not depend on cmd
        return response_bytes(exp[0], exp[1], status), exp[0], exp[1]

    def _needed(self, lookup: Callable[[int], tuple[int, int] | None]) -> int:
        while True:
            self._skip_to_sync()
            if len(self.buf) < 4:
                return 4 - len(self.buf)
            shape = self._length(lookup)
            if shape is not None:
                return max(0, shape[0] - len(self.buf))
            self.drop_sync()

    def _next(self, lookup: Callable[[int], tuple[int, int] | None]) -> Response | None:
        while not self._needed(lookup):
            n, cmd, words = self._length(lookup)
            frame = bytes(self.buf[:n])
            status, tag, count = frame[1], frame[2], frame[3]
            want = (STATUS_WORDS if cmd == Cmd.STATUS else words) - 1 if status == Status.OK else 0
            if crc16(frame[1:]) != 0 or count != want:
                self.drop_sync()
                continue
            del self.buf[:n]
            payload = frame[4:-3]
            data = list(struct.unpack(f"<{len(payload) // 4}I", payload))
            return Response(status=status, tag=tag, count=count, data=data, flags=frame[-3])
        return None

    def pop(self, cmd: int, words: int) -> Response:
        """The next response, which must be complete in the buffer (``ValueError`` otherwise)."""
        r = self.next(cmd, words)
        if r is None:
            raise ValueError("incomplete response")
        return r


_STATUS_CODES = frozenset(int(s) for s in Status)
