"""UART bridge gateware in Amaranth's simulator, driven bit by bit on its rx pin with the bytes a host sends.

Every test goes through the real receiver, frame parser, CRC check, executor, encoder and transmitter; the bus
behind it is a :class:`TxnMemory` whose addresses beyond its size answer with a bus error.
"""

from __future__ import annotations

import random

import pytest
from plazer.gateware.bridges.txn import TxnMemory
from plazer.gateware.bridges.uart import divisor_for
from plazer.sim.serial import SimulatedSerialPort

from plazer import protocol as P

TIMEOUT = 400  # bridge idle timeout in cycles (10 byte times at divisor 4)


def make_port(**kw: object) -> SimulatedSerialPort:
    kw.setdefault("divisor", 4)
    return SimulatedSerialPort(TxnMemory(64, latency=kw.pop("latency", 0)), bridge_timeout_cycles=TIMEOUT,
                               timeout=0.0004, **kw)


def exchange(port: SimulatedSerialPort, frame: bytes | list[int], cmd: int, words: int) -> P.Response:
    port.write(frame)
    parser = P.ResponseParser()
    while True:
        need = parser.needed(cmd, words)
        if not need:
            return parser.pop(cmd, words)
        got = port.read(need)
        assert got, "no response from the bridge"
        parser.feed(got)


def read(port: SimulatedSerialPort, addr: int, n: int = 1, tag: int = 0) -> P.Response:
    return exchange(port, P.encode_request(P.Cmd.READ, addr, tag=tag, count=n - 1), P.Cmd.READ, n)


def write(port: SimulatedSerialPort, addr: int, data: list[int], tag: int = 0, fixed: bool = False) -> P.Response:
    cmd = P.Cmd.WRITE_FIXED if fixed else P.Cmd.WRITE
    return exchange(port, P.encode_request(cmd, addr, tag=tag, data=data), cmd, len(data))


def test_crc_reference_value() -> None:
    assert P.crc16(b"123456789") == 0x29B1
    frame = P.encode_request(P.Cmd.READ, 0x40, tag=9, count=3)
    assert P.crc16(frame[1:]) == 0  # the residue check both ends make


def test_divisor_rejects_bad_rates() -> None:
    assert divisor_for(150e6, 3_000_000) == 50
    with pytest.raises(ValueError):
        divisor_for(25e6, 3_000_000)  # 8.33 cycles per bit: 4 % off
    with pytest.raises(ValueError):
        divisor_for(8e6, 3_000_000)


def test_status_reports_magic_version_and_counters() -> None:
    port = make_port()
    r = exchange(port, P.encode_request(P.Cmd.STATUS, 0, tag=0x33), P.Cmd.STATUS, 1)
    assert (r.status, r.tag, r.count) == (P.Status.OK, 0x33, P.STATUS_WORDS - 1)
    assert r.data[0] == P.BRIDGE_MAGIC
    assert r.data[1] & 0xFF == P.PROTOCOL_VERSION and (r.data[1] >> 8) & 0xFF == P.MAX_WORDS - 1
    assert r.data[2] == 1  # frames accepted so far, this one included
    bad = bytearray(P.encode_request(P.Cmd.READ, 0))
    bad[-1] ^= 1
    assert exchange(port, bytes(bad), P.Cmd.READ, 1).status == P.Status.BAD_CRC
    r = exchange(port, P.encode_request(P.Cmd.STATUS, 0), P.Cmd.STATUS, 1)
    assert r.data[2] == 2 and r.data[3] & 0xFFFF == 1 and (r.data[3] >> 16) & 0xFF == P.Status.BAD_CRC


def test_write_then_read_words() -> None:
    port = make_port()
    r = write(port, 0x10, [0x11223344, 0xDEADBEEF, 0x0BADF00D], tag=5)
    assert (r.status, r.tag, r.count, r.flags, r.data) == (P.Status.OK, 5, 2, 0, [])
    r = read(port, 0x0C, 5, tag=6)
    assert r.status == P.Status.OK and r.tag == 6 and not r.bus_error
    assert r.data == [0, 0x11223344, 0xDEADBEEF, 0x0BADF00D, 0]


def test_write_fixed_hits_one_address() -> None:
    port = make_port()
    assert write(port, 0x20, [1, 2, 3, 4], fixed=True).status == P.Status.OK
    assert read(port, 0x20, 2).data == [4, 0]


def test_bursts_of_max_length_and_pipelined_frames() -> None:
    """Three write frames sent back to back without waiting: all acknowledged in order, all executed."""
    port = make_port()
    words = [random.Random(1).getrandbits(32) for _ in range(64)]
    port.write(P.encode_request(P.Cmd.WRITE, 0, tag=1, data=words[:20]))
    port.write(P.encode_request(P.Cmd.WRITE, 80, tag=2, data=words[20:40]))
    port.write(P.encode_request(P.Cmd.WRITE, 160, tag=3, data=words[40:]))
    parser = P.ResponseParser()
    tags = []
    for n in (20, 20, 24):
        while parser.needed(P.Cmd.WRITE, n):
            parser.feed(port.read(parser.needed(P.Cmd.WRITE, n)))
        r = parser.pop(P.Cmd.WRITE, n)
        assert r.status == P.Status.OK
        tags.append(r.tag)
    assert tags == [1, 2, 3]
    assert read(port, 0, 64).data == words
    # a frame of the maximum length: 256 words to one (FIFO-like) address
    big = list(range(1000, 1000 + P.MAX_WORDS))
    assert write(port, 0xFC, big, fixed=True).status == P.Status.OK
    assert read(port, 0xFC).data == [big[-1]]


def test_bad_crc_is_never_executed() -> None:
    port = make_port()
    frame = bytearray(P.encode_request(P.Cmd.WRITE, 0x08, tag=4, data=[0xAAAA5555, 0x12345678]))
    frame[9] ^= 0x40  # a data byte
    r = exchange(port, bytes(frame), P.Cmd.WRITE, 2)
    assert (r.status, r.tag, r.data) == (P.Status.BAD_CRC, 4, [])
    assert read(port, 0x08, 2).data == [0, 0]
    frame = bytearray(P.encode_request(P.Cmd.WRITE, 0x08, data=[7]))
    frame[-2] ^= 0x01  # the CRC itself
    assert exchange(port, bytes(frame), P.Cmd.WRITE, 1).status == P.Status.BAD_CRC
    assert read(port, 0x08).data == [0]


@pytest.mark.parametrize("seed", range(6))
def test_any_single_bit_error_is_rejected(seed: int) -> None:
    """Flip one random bit anywhere after SYNC: the frame is NAKed (which NAK depends on the byte hit)."""
    rng = random.Random(seed)
    port = make_port()
    data = [rng.getrandbits(32) for _ in range(3)]
    frame = bytearray(P.encode_request(P.Cmd.WRITE, 0x30, tag=1, data=data))
    pos = rng.randrange(1, len(frame))
    frame[pos] ^= 1 << rng.randrange(8)
    r = exchange(port, bytes(frame), P.Cmd.WRITE, 3)
    assert r.status in (P.Status.BAD_CRC, P.Status.BAD_COMMAND, P.Status.TRUNCATED), (pos, r)
    assert read(port, 0x30, 3).data == [0, 0, 0]
    # and the bridge is back in sync for the next good frame
    assert write(port, 0x30, data).status == P.Status.OK


def test_truncated_frame_times_out_and_is_not_executed() -> None:
    port = make_port()
    frame = P.encode_request(P.Cmd.WRITE, 0x04, tag=8, data=[1, 2, 3, 4])
    r = exchange(port, frame[:13], P.Cmd.WRITE, 4)  # header and one and a bit words, then silence
    assert (r.status, r.tag) == (P.Status.TRUNCATED, 8)
    assert read(port, 0x04, 4).data == [0, 0, 0, 0]
    r = exchange(port, frame[:3], P.Cmd.WRITE, 4)  # cut inside the header
    assert r.status == P.Status.TRUNCATED
    assert write(port, 0x04, [1, 2, 3, 4]).status == P.Status.OK


def test_unknown_command_and_bad_arguments() -> None:
    port = make_port()
    r = exchange(port, P.encode_request(0x7E, 0, tag=2), P.Cmd.READ, 1)
    assert (r.status, r.tag) == (P.Status.BAD_COMMAND, 2)
    r = exchange(port, P.encode_request(P.Cmd.READ, 0x02), P.Cmd.READ, 1)  # unaligned address
    assert r.status == P.Status.BAD_COMMAND
    r = exchange(port, P.encode_request(P.Cmd.WRITE, 0x01, data=[9]), P.Cmd.WRITE, 1)
    assert r.status == P.Status.BAD_COMMAND
    r = exchange(port, P.encode_request(P.Cmd.STATUS, 0, count=1), P.Cmd.STATUS, 1)
    assert r.status == P.Status.BAD_COMMAND
    assert read(port, 0).data == [0]


def test_junk_between_frames_is_ignored() -> None:
    port = make_port()
    port.write(bytes([0x00, 0xFF, 0x5A, 0x13]))
    assert write(port, 0x00, [0xCAFE]).status == P.Status.OK
    assert read(port, 0x00).data == [0xCAFE]


def test_bus_errors_are_flagged_not_fatal() -> None:
    port = make_port()
    r = read(port, 4 * 62, 4)  # last two words exist, the next two are unmapped
    assert r.status == P.Status.OK and r.bus_error
    assert r.data[2:] == [TxnMemory.ERR_VALUE] * 2
    r = write(port, 4 * 63, [5, 6])
    assert r.status == P.Status.OK and r.bus_error
    assert read(port, 4 * 63).data == [5] and not read(port, 0).bus_error


def test_framing_error_inside_a_frame() -> None:
    port = make_port()
    frame = list(P.encode_request(P.Cmd.WRITE, 0x00, tag=3, data=[0x01020304]))
    frame[6] |= 0x100  # SimulatedSerialPort sends this byte with a 0 stop bit
    r = exchange(port, frame, P.Cmd.WRITE, 1)
    assert (r.status, r.tag) == (P.Status.FRAMING, 3)
    assert read(port, 0).data == [0]


def test_receive_overrun_is_reported() -> None:
    """A slow bus stalls the executor; bytes keep arriving until the receive FIFO overflows."""
    port = SimulatedSerialPort(TxnMemory(64, latency=3000), divisor=4, bridge_timeout_cycles=TIMEOUT,
                               timeout=0.01)
    port.write(P.encode_request(P.Cmd.WRITE, 0, tag=1, data=[1, 2, 3, 4]))  # executes for ~12000 cycles
    port.write(P.encode_request(P.Cmd.WRITE, 0x20, tag=2, data=[5]))  # waits, fully received
    port.write(P.encode_request(P.Cmd.WRITE, 0x40, tag=3, data=list(range(16))))  # overflows the FIFO
    parser = P.ResponseParser()
    got = []
    for n in (4, 1, 16):
        while parser.needed(P.Cmd.WRITE, n):
            chunk = port.read(parser.needed(P.Cmd.WRITE, n))
            assert chunk
            parser.feed(chunk)
        got.append(parser.pop(P.Cmd.WRITE, n))
    assert [(r.status, r.tag) for r in got[:2]] == [(P.Status.OK, 1), (P.Status.OK, 2)]
    assert got[2].status == P.Status.OVERRUN
    assert read(port, 0x40, 2).data == [0, 0]


def test_ranges_that_would_wrap_past_the_top_are_refused() -> None:
    """A READ/WRITE whose last word would lie beyond 0xFFFFFFFC is refused whole: BAD_RANGE, nothing run."""
    port = make_port()
    r = write(port, 0xFFFFFFFC, [0x11111111, 0x22222222], tag=7)  # the second word would wrap to 0x0
    assert (r.status, r.tag, r.flags) == (P.Status.BAD_RANGE, 7, 0)
    assert read(port, 0x0).data == [0]
    r = read(port, 0xFFFFFF00, 65, tag=8)  # the 65th word would be 0x0
    assert (r.status, r.tag, r.data) == (P.Status.BAD_RANGE, 8, [])
    # the last word itself is a valid address (unmapped behind this memory: OK with a bus error) ...
    r = read(port, 0xFFFFFF00, 64)
    assert r.status == P.Status.OK and r.bus_error and len(r.data) == 64
    # ... and WRITE_FIXED never moves, so it cannot wrap
    r = write(port, 0xFFFFFFFC, [1, 2], fixed=True)
    assert r.status == P.Status.OK and r.bus_error
    assert read(port, 0x0).data == [0]
    st = exchange(port, P.encode_request(P.Cmd.STATUS, 0), P.Cmd.STATUS, 1)
    assert st.data[3] & 0xFFFF == 2 and (st.data[3] >> 16) & 0xFF == P.Status.BAD_RANGE
