"""Serial transport: the host driver's :class:`plazer.device.Transport` over the UART bridge (pyserial).

Register reads and writes are one frame each, stop-and-wait.  Bursts (pixel pushes, result windows) are cut
into frames of at most :data:`~plazer.protocol.MAX_WORDS` words; write frames are pipelined up to
``window`` frames in flight, which the bridge supports by receiving the next frame while it executes the
previous one, so the link runs at line rate instead of paying a USB round trip per frame.

Retries: a NAK means the bridge did not execute the frame, so the frame (and every later one of the window,
which the bridge discarded while resynchronising) is sent again.  A lost or corrupted *response* to a write
is different: the write may have happened, and repeating a FIFO push would duplicate pixels, so that is
raised as :class:`~plazer.device.DeviceError` instead of guessed at.  Reads have no side effects and are
simply retried.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .. import protocol as P
from ..device import DeviceError, Transport

__all__ = ["SerialTransport", "DEFAULT_BAUD"]

DEFAULT_BAUD = 3_000_000


class SerialTransport(Transport):
    """``port`` is a device path (opened with pyserial) or an open pyserial-like object (tests pass a
    :class:`~plazer.sim.serial.SimulatedSerialPort`)."""

    name = "serial"
    has_irq = False

    def __init__(self, port: str | object, *, baud: int = DEFAULT_BAUD, timeout: float = 0.5,
                 retries: int = 3, window: int = 4, frame_words: int = P.MAX_WORDS) -> None:
        if isinstance(port, str):
            import serial

            try:
                port = serial.Serial(port, baud, timeout=timeout)
            except (serial.SerialException, ValueError) as e:
                raise DeviceError(f"cannot open serial port {port!r}: {e}") from e
        self.port = port
        self.retries = retries
        self.window = max(1, window)
        if not 1 <= frame_words <= P.MAX_WORDS:
            raise ValueError(f"frame_words must be 1..{P.MAX_WORDS}")
        self.frame_words = frame_words  # words per frame of a burst (smaller only to test the windowing)
        self._tag = 0
        self.frames_sent = 0
        self.nak_retries = 0
        self.port.reset_input_buffer()

    # ------------------------------------------------------------------ framing
    def _next_tag(self) -> int:
        self._tag = (self._tag + 1) & 0xFF
        return self._tag

    def _receive(self, parser: P.ResponseParser, cmd: int, words: int) -> P.Response | None:
        while True:
            need = parser.needed(cmd, words)
            if not need:
                try:
                    return parser.pop(cmd, words)
                except ValueError:
                    return None  # corrupted response
            chunk = self.port.read(need)
            if not chunk:
                return None  # timeout
            parser.feed(chunk)

    def _run(self, frames: list[tuple[int, int, int, list[int] | None]]) -> list[P.Response]:
        """Execute ``(cmd, addr, words, data)`` frames in order, ``window`` in flight; responses in order."""
        out: list[P.Response] = []
        i = 0
        attempts = 0
        while i < len(frames):
            batch = frames[i:i + self.window]
            sent = []
            for cmd, addr, words, data in batch:
                tag = self._next_tag()
                self.port.write(P.encode_request(cmd, addr, tag=tag, count=words - 1, data=data))
                sent.append((cmd, words, tag))
            self.frames_sent += len(sent)
            parser = P.ResponseParser()
            done = 0
            for cmd, words, tag in sent:
                r = self._receive(parser, cmd, words)
                if r is not None and r.status == P.Status.OK and r.tag == tag:
                    out.append(r)
                    done += 1
                    continue
                idempotent = all(c in (P.Cmd.READ, P.Cmd.STATUS) for c, _, _ in sent[done:])
                if r is None and not idempotent:
                    raise DeviceError("serial link: no valid response to a write frame; it may or may not "
                                      "have been executed (check the cable, baud rate and bitstream)")
                if r is not None and r.status == P.Status.OK:
                    raise DeviceError(f"serial link: response tag {r.tag} where {tag} was expected")
                attempts += 1
                if attempts > self.retries:
                    what = P.Status(r.status).name if r is not None else "no valid response"
                    raise DeviceError(f"serial link: frame rejected {attempts} times ({what})")
                self.nak_retries += 1
                # the bridge discards the rest of the window while it resynchronises: drain, then resend
                while self.port.read(64):
                    pass
                break
            i += done
        return out

    # ------------------------------------------------------------------ Transport API
    def read32(self, addr: int) -> int:
        return self._run([(P.Cmd.READ, addr, 1, None)])[0].data[0]

    def write32(self, addr: int, value: int) -> None:
        self._run([(P.Cmd.WRITE, addr, 1, [int(value) & 0xFFFFFFFF])])

    def write_burst(self, addr: int, words: Sequence[int]) -> None:
        w = [int(x) & 0xFFFFFFFF for x in words]
        n = self.frame_words
        self._run([(P.Cmd.WRITE_FIXED, addr, len(w[k:k + n]), w[k:k + n]) for k in range(0, len(w), n)])

    def write_block(self, addr: int, words: Sequence[int]) -> None:
        """Write consecutive words from ``addr`` upwards."""
        w = [int(x) & 0xFFFFFFFF for x in words]
        n = self.frame_words
        self._run([(P.Cmd.WRITE, addr + 4 * k, len(w[k:k + n]), w[k:k + n]) for k in range(0, len(w), n)])

    def read_block(self, addr: int, n: int) -> np.ndarray:
        data: list[int] = []
        for k in range(0, n, self.frame_words):
            m = min(self.frame_words, n - k)
            data += self._run([(P.Cmd.READ, addr + 4 * k, m, None)])[0].data
        return np.array(data, dtype=np.uint32)

    def bridge_status(self) -> dict:
        """The bridge's own STATUS reply: magic, protocol version, frames accepted/rejected, last NAK."""
        d = self._run([(P.Cmd.STATUS, 0, 1, None)])[0].data
        if d[0] != P.BRIDGE_MAGIC:
            raise DeviceError(f"not a PLazeR UART bridge: magic {d[0]:#010x}")
        return {
            "protocol_version": d[1] & 0xFF,
            "max_words": ((d[1] >> 8) & 0xFF) + 1,
            "frames_ok": d[2],
            "frames_rejected": d[3] & 0xFFFF,
            "last_reject": P.Status((d[3] >> 16) & 0xFF).name if (d[3] & 0xFFFF) else None,
        }

    def wait_irq(self, timeout_s: float) -> bool:
        raise NotImplementedError("the UART bridge carries no interrupt line; the driver polls STATUS")

    def close(self) -> None:
        self.port.close()
