"""The serial transport against the simulated UART bridge: the bytes the host sends go bit by bit into the
bridge gateware in Amaranth's simulator, and the bridge's transmitted bits come back as the host's input."""

from __future__ import annotations

import numpy as np
import pytest
from plazer.gateware.bridges.txn import TxnMemory
from plazer.sim.serial import SimulatedSerialPort, SoCTarget

from plazer import model
from plazer import protocol as P
from plazer.device import Device, DeviceError
from plazer.regmap import UNMAPPED_VALUE
from plazer.transports.serial import SerialTransport


class CorruptingPort:
    """Flips one bit of the ``nth`` frame the host writes (counting write calls), then behaves."""

    def __init__(self, port: SimulatedSerialPort, nth: int, byte: int) -> None:
        self.port, self.nth, self.byte, self.calls = port, nth, byte, 0

    def write(self, data: bytes) -> int:
        self.calls += 1
        if self.calls == self.nth:
            data = bytearray(data)
            data[self.byte] ^= 0x10
        return self.port.write(bytes(data))

    def __getattr__(self, name: str) -> object:
        return getattr(self.port, name)


def mem_port(**kw: object) -> SimulatedSerialPort:
    return SimulatedSerialPort(TxnMemory(1024), divisor=4, timeout=0.0004, **kw)


def test_words_bursts_and_blocks_round_trip() -> None:
    port = mem_port()
    t = SerialTransport(port, frame_words=16)  # small frames: the same windowing, less simulation
    t.write32(0x10, 0xCAFEF00D)
    assert t.read32(0x10) == 0xCAFEF00D
    block = list(range(1, 41))  # three frames
    t.write_block(0x100, block)
    assert t.read_block(0x100, 40).tolist() == block
    t.write_burst(0x40, list(range(90)))  # six WRITE_FIXED frames to one address, 4 in flight
    assert t.read32(0x40) == 89
    t.frame_words = 256
    t.write_block(0x800, list(range(257)))  # a full-size frame and one more
    assert t.read_block(0x800 + 4 * 250, 7).tolist() == list(range(250, 257))
    st = t.bridge_status()
    assert st["protocol_version"] == P.PROTOCOL_VERSION and st["frames_rejected"] == 0
    assert st["frames_ok"] == t.frames_sent  # every frame sent was accepted exactly once


def test_nak_in_a_pipelined_window_is_resent_not_duplicated() -> None:
    """The 2nd frame of a write window is corrupted: the bridge NAKs it and drops the rest of the window;
    the transport resends from there, and the FIFO-like address sees each word exactly once."""
    mem = TxnMemory(1024)
    sim_port = SimulatedSerialPort(mem, divisor=4, timeout=0.0004)
    port = CorruptingPort(sim_port, nth=2, byte=12)
    t = SerialTransport(port, frame_words=8)
    words = list(range(1000, 1000 + 40))
    t.write_block(0x000, words)  # 5 frames, consecutive addresses: any duplicate or gap would show
    assert t.nak_retries == 1
    assert t.read_block(0x000, 40).tolist() == words
    st = t.bridge_status()
    assert st["frames_rejected"] == 1 and st["last_reject"] == "BAD_CRC"


def test_retries_are_bounded() -> None:
    class AlwaysCorrupt(CorruptingPort):
        def write(self, data: bytes) -> int:
            data = bytearray(data)
            data[-1] ^= 1
            return self.port.write(bytes(data))

    t = SerialTransport(AlwaysCorrupt(mem_port(), 0, 0), retries=2)
    with pytest.raises(DeviceError, match="rejected 3 times"):
        t.read32(0)


def test_device_probe_over_serial_against_the_simulated_soc() -> None:
    """The Python driver opens the real SoC gateware through bridge + serial transport: ID, version, CAPS."""
    port = SimulatedSerialPort(SoCTarget(taps=3, max_width=16, max_height=12), divisor=4, timeout=0.002)
    t = SerialTransport(port)
    dev = Device.open(t)
    assert (dev.info.max_width, dev.info.max_height, dev.info.taps) == (16, 12, 3)
    # beyond the SoC's 8 KiB: answered by the adapter with the defined value and FLAGS.BUS_ERROR
    r = t._run([(P.Cmd.READ, 0x4000, 1, None)])[0]
    assert r.data == [UNMAPPED_VALUE] and r.bus_error


@pytest.mark.slow
def test_frame_over_serial_is_bit_exact() -> None:
    """A whole (small) frame: configure, push pixels in WRITE_FIXED bursts, poll, read the windows."""
    port = SimulatedSerialPort(SoCTarget(taps=3, max_width=16, max_height=12), divisor=4, timeout=0.002)
    dev = Device.open(SerialTransport(port))
    cfg = dev.configure(threshold=40, sigma=0.8, taps=3, min_weight=1)
    rng = np.random.default_rng(3)
    frame = rng.integers(0, 60, size=(10, 14, 3), dtype=np.uint8)
    frame[4, :, 0] = 250  # a bright red line on row 4
    frame[:, 9, 0] = 230  # and a vertical one in column 9
    got = dev.process(frame)
    want = model.process(frame, cfg)
    assert np.array_equal(got.columns, want.columns) and np.array_equal(got.rows, want.rows)


class FaultyPort:
    """Faults on the line at chosen frames (counted by the host's write calls, one per frame, from 1).

    ``stray``: bytes injected in front of that frame's reply; ``drop``: that frame's reply is lost;
    ``flip``: one bit of that reply is flipped; ``lose_request``: the request's SYNC byte is spoiled, so the
    bridge ignores the whole request and sends no reply.  Replies are told apart by their lengths, which the
    requests determine.
    """

    def __init__(self, port: SimulatedSerialPort, *, stray: dict[int, bytes] | None = None,
                 drop: set[int] | None = None, flip: set[int] | None = None,
                 lose_request: set[int] | None = None) -> None:
        self.port = port
        self.stray, self.drop, self.flip = stray or {}, drop or set(), flip or set()
        self.lose_request = lose_request or set()
        self.calls = 0
        self.replies: list[list] = []  # [frame number, bytes still to come]
        self.out = bytearray()

    def write(self, data: bytes) -> int:
        self.calls += 1
        data = bytearray(data)
        if self.calls in self.lose_request:
            data[0] = 0x00
        else:
            self.replies.append([self.calls, P.response_bytes(data[1], data[3] + 1)])
        return self.port.write(bytes(data))

    def read(self, size: int = 1) -> bytes:
        while len(self.out) < size:
            if self.replies and self.replies[0][0] in self.stray:
                self.out += self.stray.pop(self.replies[0][0])
            chunk = self.port.read(self.replies[0][1] if self.replies else size)
            if not chunk:
                break
            n, left = self.replies[0] if self.replies else (0, len(chunk))
            if n in self.flip:
                chunk = bytes([chunk[0] ^ 0x04]) + chunk[1:] if left == len(chunk) and len(chunk) > 4 else chunk
                chunk = chunk[:3] + bytes([chunk[3] ^ 0x01]) + chunk[4:] if len(chunk) > 4 else chunk
            if n not in self.drop:
                self.out += chunk
            if self.replies:
                self.replies[0][1] -= len(chunk)
                if self.replies[0][1] <= 0:
                    self.replies.pop(0)
        got = bytes(self.out[:size])
        del self.out[:size]
        return got

    def __getattr__(self, name: str) -> object:
        return getattr(self.port, name)


def once_each(t: SerialTransport, lost: int = 0) -> None:
    """Every frame the host sent, but the ``lost`` ones that never reached the bridge, was executed exactly
    once: the bridge accepted that many frames."""
    st = t.bridge_status()
    assert st["frames_ok"] == t.frames_sent - lost, (st, t.frames_sent)


@pytest.mark.parametrize("noise", [b"\x5a", b"\x5a\x00", b"\x5a\x00\x01", b"\x13\x5a\x5a"])
def test_stray_bytes_before_a_write_reply_are_skipped(noise: bytes) -> None:
    port = FaultyPort(mem_port(), stray={1: noise})
    t = SerialTransport(port)
    t.write32(0x10, 0xCAFEF00D)  # frame 1 would be the write, but the first write fetches the frame count
    assert t.read32(0x10) == 0xCAFEF00D
    port.stray = {port.calls + 2: noise}  # in front of the reply to the next write (after its count query)
    t.write32(0x14, 5)
    assert t.read32(0x14) == 5 and t.resyncs >= 1 and t.recovered == 0 and t.nak_retries == 0
    once_each(t)


def test_a_lost_write_reply_is_reported_as_executed_not_repeated() -> None:
    port = FaultyPort(mem_port(), drop={2})  # frame 1: the frame-count query; frame 2: the write
    t = SerialTransport(port)
    t.write32(0x20, 0x1234)
    assert t.recovered == 1 and t.read32(0x20) == 0x1234
    once_each(t)


def test_a_corrupted_write_reply_in_a_pipelined_burst() -> None:
    port = FaultyPort(mem_port(), flip={3})  # the 2nd of four frames in flight
    t = SerialTransport(port, frame_words=8)
    words = [0x1000 + i for i in range(32)]
    t.write_block(0x100, words)
    assert t.recovered == 1 and t.read_block(0x100, 32).tolist() == words
    once_each(t)


def test_a_lost_request_is_sent_again() -> None:
    port = FaultyPort(mem_port(), lose_request={2})
    t = SerialTransport(port)
    t.write32(0x30, 77)
    assert t.read32(0x30) == 77 and t.nak_retries == 1 and t.recovered == 0
    once_each(t, lost=1)


def test_a_lost_request_in_front_of_an_executed_write_is_raised() -> None:
    """Frame 2 of a window never reaches the bridge, frame 3 executes: resending 2 now would run the writes
    out of order, so the transport says so instead."""
    port = FaultyPort(mem_port(), lose_request={3})
    t = SerialTransport(port, frame_words=4)
    with pytest.raises(DeviceError, match="out of order"):
        t.write_burst(0x40, [0x11] * 16)
    port.lose_request = set()
    t.write32(0x44, 9)  # the link still works
    assert t.read32(0x44) == 9


def test_a_lost_reply_and_a_lost_count_are_raised() -> None:
    port = FaultyPort(mem_port(), drop={2, 3})  # the write's reply and the frame-count reply after it
    t = SerialTransport(port)
    with pytest.raises(DeviceError, match="may or may not have been executed"):
        t.write32(0x50, 1)
    port.drop = set()
    t.write32(0x50, 2)
    assert t.read32(0x50) == 2
