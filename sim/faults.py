"""Fault injection on the simulated serial link, and a bus target that logs what it executed.

:class:`FaultyLink` sits between :class:`plazer.transports.serial.SerialTransport` and a pyserial-like port
(normally :class:`plazer.sim.serial.SimulatedSerialPort`) and damages bytes in either direction at planned
positions: a bit flipped, a byte dropped, a byte duplicated, a stray byte inserted (often a SYNC byte, the
nastiest one for a parser), or the rest of a chunk cut off.  Faults are bounded: each :meth:`FaultyLink.plan`
places a given number of them at random byte positions within a given stretch of traffic, and nothing is
damaged outside it, so the link must recover once the stretch has passed.

:class:`LoggedTarget` wraps the bridge's bus target (a memory or the SoC) and appends every request it takes
to :attr:`LoggedTarget.log` from inside the simulation, so a test can count exactly which writes executed,
which executed twice and what every read saw, whatever the host was told.
"""

from __future__ import annotations

import random
from collections import Counter
from dataclasses import dataclass

from amaranth import Module, Signal
from amaranth.lib import wiring
from amaranth.lib.wiring import In
from amaranth.sim import Simulator
from plazer.gateware.bridges.txn import TxnSignature

from plazer import protocol as P

__all__ = ["FaultyLink", "LoggedTarget", "Access", "KINDS", "TO_DEVICE", "FROM_DEVICE"]

TO_DEVICE, FROM_DEVICE = "to_device", "from_device"
KINDS = ("flip", "drop", "duplicate", "insert", "cut")


@dataclass(frozen=True)
class Access:
    """One request the target took: byte address, write or read, the data written or read."""

    addr: int
    we: bool
    data: int


class LoggedTarget(wiring.Component):
    """``inner`` (any component with a slave :class:`TxnSignature` port named ``bus``) with every request it
    accepts recorded in :attr:`log`, in order.  Pass :meth:`attach` as ``extra`` to the simulated port.

    The recording costs the simulation almost nothing: a counter steps on each accepted request and each
    answered one, and a testbench wakes only when it changes.
    """

    def __init__(self, inner: wiring.Component) -> None:
        self.inner = inner
        self.log: list[Access] = []
        self._pending: list[tuple[int, bool, int]] = []
        super().__init__({"bus": In(TxnSignature())})
        self._req_n = Signal(32)
        self._resp_n = Signal(32)
        self._addr, self._we, self._wdata, self._rdata = Signal(32), Signal(), Signal(32), Signal(32)

    def elaborate(self, platform: object) -> Module:
        m = Module()
        m.submodules.inner = inner = self.inner
        wiring.connect(m, wiring.flipped(self.bus), inner.bus)
        req, resp = self.bus.req, self.bus.resp
        with m.If(req.valid & req.ready):
            m.d.sync += [self._req_n.eq(self._req_n + 1), self._addr.eq(req.payload.addr),
                         self._we.eq(req.payload.we), self._wdata.eq(req.payload.data)]
        with m.If(resp.valid & resp.ready):
            m.d.sync += [self._resp_n.eq(self._resp_n + 1), self._rdata.eq(resp.payload.data)]
        return m

    def attach(self, sim: Simulator) -> None:
        sim.add_testbench(self._watch_requests, background=True)
        sim.add_testbench(self._watch_responses, background=True)

    async def _watch_requests(self, ctx: object) -> None:
        while True:
            await ctx.changed(self._req_n)
            self._pending.append((ctx.get(self._addr), bool(ctx.get(self._we)), ctx.get(self._wdata)))

    async def _watch_responses(self, ctx: object) -> None:
        # The target answers its requests in order, one response each: the k-th response ends the k-th request.
        while True:
            await ctx.changed(self._resp_n)
            addr, we, wdata = self._pending.pop(0)
            self.log.append(Access(addr, we, wdata if we else ctx.get(self._rdata)))


@dataclass
class _Fault:
    at: int  # byte position in its direction's traffic
    kind: str
    direction: str
    byte: int  # the bit to flip (flip) or the byte to insert (insert)


class FaultyLink:
    """A pyserial-like port that damages bytes at planned positions, in both directions.

    Positions count the bytes that passed in each direction since the link was made.  :attr:`injected`
    counts faults by ``direction_kind``.
    """

    def __init__(self, port: object, seed: int | None = None) -> None:
        self.port = port
        self.rng = random.Random(seed)
        self.sent = 0  # bytes the host wrote (before damage)
        self.received = 0  # bytes the device sent (before damage)
        self._faults: list[_Fault] = []
        self._rx = bytearray()
        self.injected: Counter[str] = Counter()

    # ---- planning --------------------------------------------------------------------------------------
    def plan(self, n: int, span: dict[str, int], *, kinds: tuple[str, ...] = KINDS) -> None:
        """``n`` faults at random positions within the next ``span[direction]`` bytes of the directions
        ``span`` names (the host sends more bytes than it receives, so the spans differ)."""
        directions = sorted(span)
        for _ in range(n):
            d = self.rng.choice(directions)
            base = self.sent if d == TO_DEVICE else self.received
            kind = self.rng.choice(kinds)
            sync = P.SYNC_REQ if d == TO_DEVICE else P.SYNC_RSP
            byte = self.rng.choice([sync, sync, self.rng.randrange(256)]) if kind == "insert" else \
                self.rng.randrange(8)
            self._faults.append(_Fault(base + self.rng.randrange(span[d]), kind, d, byte))
        self._faults.sort(key=lambda f: f.at)

    def clear(self) -> None:
        """Drop the faults not injected yet (the faulty stretch is over)."""
        self._faults.clear()

    @property
    def pending(self) -> int:
        return len(self._faults)

    # ---- damage ------------------------------------------------------------------------------------------
    def _damage(self, data: bytes, direction: str, start: int) -> bytes:
        todo = [f for f in self._faults if f.direction == direction and start <= f.at < start + len(data)]
        if not todo:
            return data
        out = bytearray()
        pos = 0
        for f in todo:
            self._faults.remove(f)
            i = f.at - start
            if i < pos:
                continue  # inside a stretch an earlier fault already cut off
            out += data[pos:i]
            b = data[i]
            if f.kind == "flip":
                out.append(b ^ (1 << f.byte))
                pos = i + 1
            elif f.kind == "drop":
                pos = i + 1
            elif f.kind == "duplicate":
                out += bytes([b, b])
                pos = i + 1
            elif f.kind == "insert":
                out += bytes([f.byte, b])
                pos = i + 1
            else:  # cut: nothing more of this chunk arrives
                pos = len(data)
            self.injected[f"{direction}_{f.kind}"] += 1
        out += data[pos:]
        return bytes(out)

    # ---- pyserial-like API ----------------------------------------------------------------------------
    def write(self, data: bytes) -> int:
        data = bytes(data)
        damaged = self._damage(data, TO_DEVICE, self.sent)
        self.sent += len(data)
        self.port.write(damaged)
        return len(data)

    def read(self, size: int = 1) -> bytes:
        while len(self._rx) < size:
            chunk = self.port.read(size - len(self._rx))
            if not chunk:
                break  # the port's timeout: the line was quiet
            damaged = self._damage(chunk, FROM_DEVICE, self.received)
            self.received += len(chunk)
            self._rx += damaged
        out = bytes(self._rx[:size])
        del self._rx[:size]
        return out

    @property
    def in_waiting(self) -> int:
        return len(self._rx) + self.port.in_waiting

    def reset_input_buffer(self) -> None:
        self._rx.clear()
        self.port.reset_input_buffer()

    def __getattr__(self, name: str) -> object:
        return getattr(self.port, name)
