"""The results-packet reader delivers exactly the intact packets, whatever noise, cuts and damage surround them."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from plazer import packets as K


@st.composite
def windows(draw: st.DrawFn) -> tuple[K.WindowResult, ...]:
    indices = sorted(draw(st.sets(st.integers(0, K.MAX_PACKET_WINDOWS - 1), min_size=1, max_size=3)))
    out = []
    for i in indices:
        axis = draw(st.sampled_from([1, 2, 3]))
        x0, y0 = draw(st.integers(0, 30)), draw(st.integers(0, 30))
        x1, y1 = x0 + draw(st.integers(1, 24)), y0 + draw(st.integers(1, 24))
        nc = x1 - x0 if axis & 1 else 0
        nr = y1 - y0 if axis & 2 else 0
        # positions with the sentinel and with bytes that look like MAGIC, so the payload holds false starts
        pos = draw(st.lists(st.sampled_from([0xFFFF, 0x4CD5, 0xD54C, 0, 1]) | st.integers(0, 0xFFFF),
                            min_size=nc + nr, max_size=nc + nr))
        out.append(K.window_result(i, axis, (x0, y0, x1, y1), pos[:nc], pos[nc:]))
    return tuple(out)


@st.composite
def packets(draw: st.DrawFn, frame: int) -> K.ResultsPacket:
    return K.ResultsPacket(frame=frame, timestamp=draw(st.integers(0, (1 << 64) - 1)),
                           errors=draw(st.integers(0, 0xFFFF)), frac_bits=draw(st.sampled_from([4, 5, 6])),
                           windows=draw(windows()), flags=draw(st.sampled_from([0, 1, 3])))


noise = st.lists(st.binary(max_size=10) | st.just(K.MAGIC) | st.just(K.MAGIC + bytes([K.PACKET_VERSION, 1, 6, 0])),
                 max_size=3).map(b"".join)


def read_all(stream: bytes, chunk: int) -> tuple[list[K.ResultsPacket], K.PacketReader]:
    reader = K.PacketReader()
    got: list[K.ResultsPacket] = []
    for at in range(0, len(stream), chunk):
        got += reader.feed(stream[at:at + chunk])
    got += reader.flush()
    return got, reader


@given(st.integers(0, (1 << 32) - 1).flatmap(packets))
def test_a_packet_survives_the_round_trip(packet: K.ResultsPacket) -> None:
    got, reader = read_all(K.encode_packet(packet), 7)
    assert got == [packet]
    assert (reader.packets, reader.corrupt, reader.dropped, reader.skipped) == (1, 0, 0, 0)


@settings(max_examples=300, deadline=None)
@given(data=st.data(), n=st.integers(1, 6), chunk=st.integers(1, 80))
def test_bad_packets_are_counted_and_dropped_and_the_next_good_one_decoded(data: st.DataObject, n: int,
                                                                            chunk: int) -> None:
    stream = bytearray(data.draw(noise))
    intact: list[K.ResultsPacket] = []
    damaged_with_magic = 0
    for frame in range(n):
        p = data.draw(packets(frame))
        wire = K.encode_packet(p)
        fate = data.draw(st.sampled_from(["intact", "cut", "flip"]))
        if fate == "cut":
            # what follows a cut is never the missing byte, or the "cut" packet would be whole again
            at = data.draw(st.integers(0, len(wire) - 1))
            wire = wire[:at] + bytes([wire[at] ^ 0xFF])
        elif fate == "flip":
            at = data.draw(st.integers(0, len(wire) - 1))
            wire = wire[:at] + bytes([wire[at] ^ data.draw(st.integers(1, 255))]) + wire[at + 1:]
        if fate == "intact":
            intact.append(p)
        elif wire[:2] == K.MAGIC:
            damaged_with_magic += 1
        stream += wire + data.draw(noise)
    got, reader = read_all(bytes(stream), chunk)
    assert got == intact  # every intact packet, in order, and nothing else: no wrong data delivered
    assert reader.packets == len(intact)
    assert reader.corrupt >= damaged_with_magic
    frames = [p.frame for p in intact]
    assert reader.dropped == (frames[-1] - frames[0] + 1 - len(frames) if frames else 0)
    assert not reader.buf


def test_a_corrupt_length_does_not_swallow_the_packets_behind_it() -> None:
    w = K.window_result(0, K.AXIS_COLS, (0, 0, 640, 480), np.arange(640, dtype=np.uint16))
    first, second = (K.ResultsPacket(f, 1000 * f, 0, 6, (w,)) for f in (7, 8))
    wire = bytearray(K.encode_packet(first))
    wire[len(K.MAGIC) + K.HEADER.size + 6] ^= 0x10  # x1 of window 0: a longer packet than was sent
    reader = K.PacketReader()
    assert reader.feed(bytes(wire[:200])) == []
    assert reader.feed(bytes(wire[200:]) + K.encode_packet(second)) == [second]
    assert (reader.packets, reader.corrupt, reader.dropped) == (1, 1, 0)


def test_a_missing_frame_number_counts_as_dropped() -> None:
    w = K.window_result(1, K.AXIS_ROWS, (3, 4, 5, 9), rows=[1, 2, 3, 4, 0xFFFF])
    reader = K.PacketReader()
    got = reader.feed(b"".join(K.encode_packet(K.ResultsPacket(f, 0, 0, 5, (w,))) for f in (0, 1, 4, 5)))
    assert [p.frame for p in got] == [0, 1, 4, 5]
    assert (reader.dropped, reader.corrupt) == (2, 0)


def test_the_encoder_refuses_what_a_device_cannot_send() -> None:
    w = K.window_result(0, K.AXIS_COLS, (0, 0, 2, 1), [1, 2])
    with pytest.raises(ValueError, match="1..4 windows"):
        K.encode_packet(K.ResultsPacket(0, 0, 0, 6, ()))
    with pytest.raises(ValueError, match="out of order"):
        K.encode_packet(K.ResultsPacket(0, 0, 0, 6, (w, w)))
    with pytest.raises(ValueError, match="rectangle needs"):
        K.window_result(0, K.AXIS_COLS, (0, 0, 3, 1), [1, 2])
    with pytest.raises(ValueError, match="bits no device sets"):
        K.encode_packet(K.ResultsPacket(0, 0, 0, 6, (w,), flags=4))


def test_unknown_flags_are_a_corrupt_header() -> None:
    """A header with a flag bit no device sets is noise that happens to start with MAGIC, even with good CRCs."""
    w = K.window_result(0, K.AXIS_COLS, (0, 0, 2, 1), [1, 2])
    good = K.encode_packet(K.ResultsPacket(3, 0, 0, 6, (w,), flags=K.FLAG_LASER_LIT))
    head = bytearray(good[2:2 + K.header_bytes(1) - 4])
    head[3] |= 0x80
    bad = K.MAGIC + bytes(head) + struct.pack(">H", K.crc16(bytes(head))) + good[K.header_bytes(1):]
    reader = K.PacketReader()
    got = reader.feed(bad + good)
    assert [(p.frame, p.flags, p.laser_lit, p.background_subtracted) for p in got] == [(3, 1, True, False)]
    assert reader.corrupt >= 1


@given(st.binary(max_size=300))
def test_the_packet_crc_is_the_bridge_crc(data: bytes) -> None:
    from plazer.protocol import crc16

    assert K.crc16(data) == crc16(data)
