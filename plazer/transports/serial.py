"""Serial transport: the host driver's :class:`plazer.device.Transport` over the UART bridge (pyserial).

Register reads and writes are one frame each, stop-and-wait.  Bursts (pixel pushes, result windows) are cut
into frames of at most :data:`~plazer.protocol.MAX_WORDS` words; write frames are pipelined up to
``window`` frames in flight, which the bridge supports by receiving the next frame while it executes the
previous one, so the link runs at line rate instead of paying a USB round trip per frame.

Noise: the response parser resynchronises (a stray byte or a corrupted response costs the bytes it spoils,
never the responses behind it).  Retries: a NAK means the bridge did not execute the frame, so the frame
(and every later one of the window, which the bridge discarded while resynchronising) is sent again.  A lost
or corrupted *response* to a write is different: the write may have happened, and repeating a FIFO push
would duplicate pixels.  The transport then asks the bridge how many frames it has accepted (the STATUS
reply's counter, which it tracks from the first write on): the frames that executed are reported as
executed, only the others are sent again, so nothing executes twice.  Only when that count cannot be
learned either (the STATUS reply is lost too) is the write raised as :class:`~plazer.device.DeviceError`
instead of guessed at.  Reads have no side effects and are simply retried.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .. import protocol as P
from ..device import DeviceError, Transport

__all__ = ["SerialTransport", "DEFAULT_BAUD"]

DEFAULT_BAUD = 3_000_000
_WRITES = (P.Cmd.WRITE, P.Cmd.WRITE_FIXED)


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
        self.recovered = 0  # writes whose responses were lost, found executed by the bridge's frame count
        self.resyncs = 0  # candidate responses the parser rejected (noise on the line)
        self.last_err = 0
        self._accepted: int | None = None  # the bridge's accepted-frame counter as of the last response
        self.port.reset_input_buffer()

    # ------------------------------------------------------------------ framing
    def _next_tag(self) -> int:
        self._tag = self._tag % 255 + 1  # 1..255: the bridge answers a frame cut before its TAG with TAG 0
        return self._tag

    def _send(self, batch: list[tuple[int, int, int, list[int] | None]]) -> list[tuple[int, int, int]]:
        sent = []
        for cmd, addr, words, data in batch:
            tag = self._next_tag()
            self.port.write(P.encode_request(cmd, addr, tag=tag, count=words - 1, data=data))
            sent.append((cmd, words, tag))
        self.frames_sent += len(sent)
        return sent

    def _collect(self, sent: list[tuple[int, int, int]]) -> tuple[dict[int, P.Response], int]:
        """Responses to the frames in flight, by TAG, until each has one or the line goes quiet; and the number
        of NAKs that name no frame of the window.  The parser skips noise and late answers to older frames."""
        expected = {tag: (cmd, words) for cmd, words, tag in sent}
        got: dict[int, P.Response] = {}
        anonymous = 0
        parser = P.ResponseParser()
        while len(got) < len(sent):
            r = parser.next_for({t: e for t, e in expected.items() if t not in got})
            if r is not None:
                if r.tag in expected and r.tag not in got:
                    got[r.tag] = r
                else:
                    anonymous += 1
                continue
            chunk = self.port.read(parser.needed_for({t: e for t, e in expected.items() if t not in got}))
            if chunk:
                parser.feed(chunk)
            elif not parser.drop_sync():  # a cut response: look behind its SYNC before giving up
                break
        self.resyncs += parser.resyncs
        return got, anonymous

    def _drain(self) -> None:
        """Wait for the line to go quiet (the bridge discards input until it is idle, then sends its NAK)."""
        while self.port.read(64):
            pass

    def _accepted_count(self) -> int | None:
        """The bridge's count of accepted frames, from a STATUS frame (which counts itself); None if no clean
        reply came (then an unknown number of those STATUS frames were counted)."""
        for _ in range(self.retries + 1):
            sent = self._send([(P.Cmd.STATUS, 0, 1, None)])
            got, _ = self._collect(sent)
            r = got.get(sent[0][2])
            if r is None:
                return None
            if r.status == P.Status.OK:
                return r.data[2]
            self._drain()  # a NAK: this STATUS was not counted; ask again
        return None

    def _run(self, frames: list[tuple[int, int, int, list[int] | None]]) -> list[P.Response]:
        """Execute ``(cmd, addr, words, data)`` frames in order, ``window`` in flight; responses in order.

        Per window: frames with an OK response executed, frames with a NAK did not; when frames are left
        without a response and one of them is a write, the bridge's accepted-frame count says how many of
        them executed.  The executed frames must be the first ones of the window (the bridge executes in
        order); then they count as done and the rest is sent again.  Any other outcome (a request lost in front
        of one that executed, or a count that cannot be read) is raised, never repeated: nothing executes twice.
        """
        out: list[P.Response] = []
        i = 0
        attempts = 0
        while i < len(frames):
            batch = frames[i:i + self.window]
            writes = any(c in _WRITES for c, *_ in batch)
            if writes and self._accepted is None:
                self._accepted = self._accepted_count()
            known = self._accepted
            sent = self._send(batch)
            got, anonymous = self._collect(sent)
            ok = [t in got and got[t].status == P.Status.OK for _, _, t in sent]
            missing = [t not in got for _, _, t in sent]
            executed = ok[:]
            if any(missing):
                unknown_writes = any(m and c in _WRITES for m, (c, _, _) in zip(missing, sent))
                if unknown_writes:
                    self._drain()
                    count = self._accepted_count()
                    self._accepted = count
                    n_more = None if known is None or count is None else (count - 1 - known - sum(ok)) & 0xFFFFFFFF
                    if n_more == 0:
                        pass  # none of the unanswered frames executed
                    elif n_more == sum(missing):
                        executed = [a or b for a, b in zip(ok, missing)]
                        self.recovered += n_more
                    else:
                        raise DeviceError(
                            "serial link: no valid response to a write frame, and the bridge's frame count "
                            + ("could not be read" if n_more is None else f"says {n_more} of {sum(missing)} "
                               "unanswered frames executed")
                            + "; it may or may not have been executed (check the cable, baud rate and bitstream)")
                else:
                    self._accepted = None  # an unanswered read may or may not have been counted
            elif self._accepted is not None:
                self._accepted = (self._accepted + sum(ok)) & 0xFFFFFFFF  # a NAKed frame is not counted
            for cmd, _, tag in sent:
                r = got.get(tag)
                if cmd == P.Cmd.STATUS and r is not None and r.status == P.Status.OK:
                    self._accepted = r.data[2]
            done = 0
            while done < len(sent) and executed[done]:
                cmd, words, tag = sent[done]
                r = got.get(tag)
                if r is None and cmd not in _WRITES:
                    break  # an executed read whose data was lost: read it again (no side effects)
                out.append(r if r is not None else P.Response(P.Status.OK, tag, words - 1, [], 0))
                done += 1
            if any(e and c in _WRITES for (c, _, _), e in zip(sent[done:], executed[done:])):
                raise DeviceError("serial link: a frame was lost in front of a write that executed; the writes "
                                  "ran out of order (check the cable, baud rate and bitstream)")
            i += done
            if done == len(sent):
                continue
            attempts += 1
            if attempts > self.retries:
                r = got.get(sent[done][2])
                what = P.Status(r.status).name if r is not None else "no valid response"
                if anonymous and r is None:
                    what = "NAK"
                raise DeviceError(f"serial link: frame rejected {attempts} times ({what})")
            self.nak_retries += 1
            # the bridge discards the rest of the window while it resynchronises: drain, then resend
            self._drain()
        return out

    # ------------------------------------------------------------------ Transport API
    def _read32(self, addr: int) -> int:
        return self._checked(addr, self._run([(P.Cmd.READ, addr, 1, None)]))[0].data[0]

    def _write32(self, addr: int, value: int) -> None:
        self._checked(addr, self._run([(P.Cmd.WRITE, addr, 1, [value])]))

    def _write_burst(self, addr: int, words: Sequence[int]) -> None:
        w = [int(x) & 0xFFFFFFFF for x in words]
        n = self.frame_words
        self._checked(addr, self._run([(P.Cmd.WRITE_FIXED, addr, len(w[k:k + n]), w[k:k + n])
                                       for k in range(0, len(w), n)]))

    def write_block(self, addr: int, words: Sequence[int]) -> None:
        """Write consecutive words from ``addr`` upwards."""
        self.check_window(addr, len(words))
        w = [int(x) & 0xFFFFFFFF for x in words]
        n = self.frame_words
        self._checked(addr, self._run([(P.Cmd.WRITE, addr + 4 * k, len(w[k:k + n]), w[k:k + n])
                                       for k in range(0, len(w), n)]))

    def _read_block(self, addr: int, n: int) -> np.ndarray:
        data: list[int] = []
        for k in range(0, n, self.frame_words):
            m = min(self.frame_words, n - k)
            data += self._checked(addr, self._run([(P.Cmd.READ, addr + 4 * k, m, None)]))[0].data
        return np.array(data, dtype=np.uint32)

    def _checked(self, addr: int, responses: list[P.Response]) -> list[P.Response]:
        """Record FLAGS.BUS_ERROR as :attr:`last_err` (1: an access hit an unmapped address, as the simulated
        SoC reports it; the SoC also sets ERRORS.UNMAPPED)."""
        self.last_err = int(any(r.bus_error for r in responses))
        return responses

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

    def close(self) -> None:
        self.port.close()
