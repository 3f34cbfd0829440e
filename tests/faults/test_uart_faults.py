"""Random corruption, cuts, duplicates and stray bytes in both directions of the simulated UART link.

The host (:class:`plazer.transports.serial.SerialTransport`) talks to the real bridge gateware in Amaranth's
simulator through :class:`plazer.sim.faults.FaultyLink`; behind the bridge a memory whose every bus access is
logged (:class:`plazer.sim.faults.LoggedTarget`).  Every word the host writes is unique, so the log tells
exactly what executed.  Per sequence a few faults land within a bounded stretch of traffic; then:

- nothing executed twice (no written word appears twice in the log);
- nothing wrong was returned (a read returns what the memory held when the bridge read it);
- nothing reported done was lost (a write call that returned has every word in the log exactly once; a call
  that raised :class:`~plazer.device.DeviceError` may have executed some words, each at most once);
- the link recovers: once the stretch is over, a write and a read-back succeed.
"""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest
from plazer.gateware.bridges.txn import TxnMemory
from plazer.sim.faults import FROM_DEVICE, TO_DEVICE, FaultyLink, LoggedTarget
from plazer.sim.serial import SimulatedSerialPort
from reliability import record, scale, seed

from plazer.device import DeviceError
from plazer.transports.serial import SerialTransport

MEM_WORDS = 64
FIFO = 4 * (MEM_WORDS - 1)  # one address written with WRITE_FIXED, like the pixel port
SPAN = {TO_DEVICE: 120, FROM_DEVICE: 50}


class Link:
    """One simulated link with its logged memory; sequences share it (a fresh simulation costs seconds)."""

    def __init__(self, rng_seed: int) -> None:
        self.target = LoggedTarget(TxnMemory(MEM_WORDS))
        self.port = SimulatedSerialPort(self.target, divisor=4, timeout=0.0004, extra=self.target.attach)
        self.link = FaultyLink(self.port, seed=rng_seed)
        self.t = SerialTransport(self.link, frame_words=8, window=4)
        self.rng = np.random.default_rng(rng_seed)
        self.next_value = 1
        self.figures: Counter[str] = Counter()

    def unique(self, n: int) -> list[int]:
        """Words never written before (an odd multiplier is a bijection of 32-bit integers)."""
        out = [(v * 0x9E3779B1) & 0xFFFFFFFF for v in range(self.next_value, self.next_value + n)]
        self.next_value += n
        return out

    # ---- ground truth from the log ---------------------------------------------------------------------
    def memory_at(self, upto: int) -> dict[int, int]:
        mem: dict[int, int] = {}
        for a in self.target.log[:upto]:
            if a.we:
                mem[a.addr] = a.data
        return mem

    def read_values(self, addr: int, start: int) -> set[int]:
        """Every value the bridge read from ``addr`` since log entry ``start`` (one per execution)."""
        return {a.data for a in self.target.log[start:] if not a.we and a.addr == addr}

    # ---- one call, checked ---------------------------------------------------------------------------------
    def call(self) -> None:
        t, rng = self.t, self.rng
        kind = rng.choice(["write32", "write_block", "write_burst", "read32", "read_block"],
                          p=[0.25, 0.2, 0.2, 0.2, 0.15])
        start = len(self.target.log)
        self.figures["operations"] += 1
        written: list[int] = []
        got: list[int] | None = None
        addrs: list[int] = []
        raised = False
        try:
            if kind == "write32":
                written = self.unique(1)
                t.write32(4 * int(rng.integers(0, MEM_WORDS - 1)), written[0])
            elif kind == "write_block":
                n = int(rng.integers(1, 20))
                a = 4 * int(rng.integers(0, MEM_WORDS - 1 - n))
                written = self.unique(n)
                t.write_block(a, written)
            elif kind == "write_burst":
                written = self.unique(int(rng.integers(1, 20)))
                t.write_burst(FIFO, written)
            elif kind == "read32":
                addrs = [4 * int(rng.integers(0, MEM_WORDS))]
                got = [t.read32(addrs[0])]
            else:
                n = int(rng.integers(1, 20))
                a = 4 * int(rng.integers(0, MEM_WORDS - n))
                addrs = [a + 4 * i for i in range(n)]
                got = [int(v) for v in t.read_block(a, n)]
        except DeviceError:
            raised = True
            self.figures["reported_failures"] += 1
        log = self.target.log[start:]
        done = Counter(a.data for a in log if a.we)
        if written:
            if not raised:
                self.figures["lost"] += sum(done[w] == 0 for w in written)
            elif all(done[w] for w in written):
                self.figures["raised_but_executed"] += 1  # safe, but the host could not tell it had worked
        if got is not None:
            self.figures["wrong_data"] += sum(v not in self.read_values(a, start) for a, v in zip(addrs, got))

    def executed_twice(self) -> int:
        c = Counter(a.data for a in self.target.log if a.we)
        return sum(n - 1 for n in c.values() if n > 1)

    def recovered(self) -> bool:
        """A clean write and read-back once the faulty stretch is over."""
        self.link.clear()
        try:
            v = self.unique(1)[0]
            self.t.write32(0, v)
            return self.t.read32(0) == v and self.memory_at(len(self.target.log)).get(0) == v
        except DeviceError:
            return False


def run_sequences(n: int, *, directions: tuple[str, ...], rng_seed: int) -> Counter[str]:
    link = Link(rng_seed)
    for _ in range(n):
        # Spans about the traffic of the calls that follow, so nearly every planned fault lands.
        link.link.plan(int(link.rng.integers(1, 4)), span={d: SPAN[d] for d in directions})
        for _ in range(int(link.rng.integers(2, 6))):
            link.call()
        link.figures["sequences"] += 1
        link.figures["recoveries" if link.recovered() else "not_recovered"] += 1
    link.figures["executed_twice"] = link.executed_twice()
    for k, v in link.link.injected.items():
        link.figures[f"fault_{k}"] += v
    link.figures["faults"] = sum(link.link.injected.values())
    link.figures["retries"] = link.t.nak_retries
    link.figures["recovered_by_count"] = link.t.recovered
    return link.figures


@pytest.mark.parametrize("directions", [(TO_DEVICE,), (FROM_DEVICE,), (TO_DEVICE, FROM_DEVICE)],
                         ids=["to_device", "from_device", "both"])
def test_uart_faults_lose_nothing_and_recover(directions: tuple[str, ...]) -> None:
    s = seed()
    rng_seed = (s if s is not None else int(np.random.default_rng().integers(2**31))) + len(directions) * 1000 \
        + (directions[0] == FROM_DEVICE)
    f = run_sequences(4 * scale(), directions=directions, rng_seed=rng_seed)
    record("uart", **{k: v for k, v in f.items()})
    assert f["faults"] > 0
    bad = {k: f[k] for k in ("executed_twice", "wrong_data", "lost", "not_recovered") if f[k]}
    assert not bad, (f"seed {rng_seed}", bad, dict(f))


class _BlindRetry(SerialTransport):
    """What the properties must catch: a transport that sends a write again whenever its reply is lost."""

    def _write32(self, addr: int, value: int) -> None:
        for _ in range(3):
            try:
                return super()._write32(addr, value)
            except DeviceError:
                continue


def test_the_log_catches_a_write_executed_twice() -> None:
    """The counting is exact: with every write's reply cut, a blind retry shows up as executed twice."""
    link = Link(5)
    link.t = _BlindRetry(link.link, frame_words=8)
    link.t.retries = 0
    v = link.unique(1)[0]
    link.link.plan(1, span={FROM_DEVICE: 1}, kinds=("cut",))  # the first reply byte and the rest: gone
    link.t._accepted_count = lambda: None  # and no frame count to learn the truth from
    link.t.write32(8, v)
    assert link.executed_twice() >= 1
    assert link.memory_at(len(link.target.log))[8] == v
