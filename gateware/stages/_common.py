"""Small building blocks the stages share: delay lines, registered adder trees, LUT multipliers, config latches.

Every stage is a fixed-latency pipeline that advances every clock; ``valid`` travels along with the data, so
a bubble in the input is a bubble in the output and no stage ever needs to stall.
"""

from __future__ import annotations

from amaranth.hdl import Module, Mux, Shape, Signal, Value, unsigned


def delay(m: Module, sig: Value, n: int, name: str) -> Value:
    """``sig`` delayed by ``n`` clocks (a plain shift register; ``n == 0`` returns ``sig``)."""
    cur = sig
    for k in range(n):
        nxt = Signal(sig.shape(), name=f"{name}_d{k + 1}")
        m.d.sync += nxt.eq(cur)
        cur = nxt
    return cur


def delay_line(m: Module, sig: Value, n: int, name: str) -> list[Value]:
    """``[sig, sig delayed 1, ..., sig delayed n]``."""
    out = [sig]
    for k in range(n):
        nxt = Signal(sig.shape(), name=f"{name}_d{k + 1}")
        m.d.sync += nxt.eq(out[-1])
        out.append(nxt)
    return out


def adder_tree(m: Module, terms: list[Value], name: str, width: int) -> tuple[Signal, int]:
    """Registered binary adder tree: one register per level, so no path holds more than one adder.

    Returns the sum and its latency in clocks (``ceil(log2(len(terms)))``, at least 1: a single term is
    still registered once so every caller sees a registered result).
    """
    level = list(terms)
    lat = 0
    while len(level) > 1 or lat == 0:
        nxt = []
        for k in range(0, len(level), 2):
            s = Signal(width, name=f"{name}_l{lat}_{k // 2}")
            pair = level[k : k + 2]
            m.d.sync += s.eq(pair[0] + pair[1] if len(pair) == 2 else pair[0])
            nxt.append(s)
        level = nxt
        lat += 1
    return level[0], lat


def lut_product_terms(a: Value, b: Value) -> list[Value]:
    """Partial products of ``a * b`` (one per bit of ``b``), for a multiplier built from LUTs.

    The pipeline's DSP budget (16 MULT18X18D at 15 taps) goes entirely to the two blur passes, so the
    intensity weights and the centroid's ``w * index`` are shift-and-add: written as muxes and adds, yosys
    never sees a ``$mul`` and keeps them out of the DSP blocks.
    """
    return [Mux(b[i], a << i, 0) for i in range(len(b))]


class Latch:
    """Per-frame copies of a configuration value for the pipeline levels that use it.

    A stage samples its config when the start-of-frame token enters (``level 1`` copy, used one level after
    the input register); deeper levels take a chained copy when the start-of-frame token passes the level
    before them.  So tokens of the previous frame still inside the stage keep using the previous frame's
    values, and the config port only has to be valid in the cycle the start-of-frame token enters.
    """

    def __init__(self, m: Module, config: Value, valid: list[Value], first: list[Value], name: str):
        self._m, self._cfg, self._valid, self._first, self._name = m, config, valid, first, name
        self._copies: dict[int, Value] = {}

    def at(self, level: int) -> Value:
        """The copy valid for the token at ``level`` (``level >= 1``)."""
        assert level >= 1
        if level not in self._copies:
            src = self._cfg if level == 1 else self.at(level - 1)
            reg = Signal(self._cfg.shape(), name=f"{self._name}_cfg{level}")
            with self._m.If(self._valid[level - 1] & self._first[level - 1]):
                self._m.d.sync += reg.eq(src)
            self._copies[level] = reg
        return self._copies[level]


def clamp_u8(value: Value) -> Value:
    """``min(255, value)`` for an unsigned value."""
    return Mux(value[8:].any(), 255, value[:8]) if len(value) > 8 else value


def ushape(n: int) -> Shape:
    return unsigned(n)
