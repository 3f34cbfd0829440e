"""Small building blocks the stages share: delay lines, registered adder trees, LUT multipliers, config latches.

Every stage is a fixed-latency pipeline that advances every clock; ``valid`` travels along with the data, so
a bubble in the input is a bubble in the output and no stage ever needs to stall.
"""

from __future__ import annotations

from amaranth.hdl import Cat, Const, Module, Mux, Shape, Signal, Value, unsigned
from amaranth.lib import data


def delay(m: Module, sig: Value, n: int, name: str) -> Value:
    """``sig`` delayed by ``n`` clocks (``n == 0`` returns ``sig``)."""
    return delay_line(m, sig, n, name)[-1]


def delay_line(m: Module, sig: Value, n: int, name: str, own: bool = False) -> list[Value]:
    """``[sig, sig delayed 1, ..., sig delayed n]``.

    The levels are slices of one wide shift register rather than ``n`` signals: the same flip-flops in
    hardware, but Amaranth's simulator updates one signal per clock instead of ``n``, which is most of the
    difference between a full frame in one minute and in three.  ``own``: the register is this caller's
    alone (named like :func:`fanout`'s copies, so yosys does not merge it with an identical delay line of
    a stage elsewhere on the chip).
    """
    if n == 0:
        return [sig]
    layout = sig.shape() if isinstance(sig, data.View) else None
    raw = sig.as_value() if isinstance(sig, data.View) else sig
    w = len(raw)
    if w == 0:
        return [sig] * (n + 1)
    sr = Signal(w * n, name=f"{name}_sr_fanout" if own else f"{name}_sr")
    m.d.sync += sr.eq(Cat(raw, sr[: w * (n - 1)]) if n > 1 else raw)
    levels = [sr[w * k : w * (k + 1)] for k in range(n)]
    if layout is not None:
        levels = [data.View(layout, v) for v in levels]
    return [sig, *levels]


def fanout(m: Module, sig: Value, n: int, name: str) -> list[Signal]:
    """``n`` registered copies of ``sig`` (one clock late), to share out a signal that enables hundreds of
    flip-flops across the chip: from one flip-flop that net spends most of a 150 MHz clock on routing alone;
    or one copy of its own for logic that would otherwise share a register with logic far away.  The
    copies' names end in ``_fanout``, which the build recipe (:data:`plazer.build.toolchain.KEEP_COPIES`)
    keeps yosys from merging back into one."""
    copies = [Signal(len(sig), name=f"{name}{k}_fanout") for k in range(n)]
    m.d.sync += [c.eq(sig) for c in copies]
    return copies


def at_least_registered(m: Module, a: Value, b: Value, name: str) -> Value:
    """``a >= b`` (unsigned) for the ``a`` and ``b`` of the clock before: the compares of their high and low
    halves are registered, and the value returned joins them (one gate).  A compare of 13-bit coordinates or
    20-bit sums alone nearly fills a 150 MHz clock once its inputs' routes are counted; half as wide, with
    the join in the next clock, it leaves room for both."""
    n = max(len(a), len(b))
    a = Cat(a.as_unsigned(), Const(0, n - len(a)))
    b = Cat(b.as_unsigned(), Const(0, n - len(b)))
    k = n // 2
    halves = Signal(3, name=f"{name}_cmp")  # high greater, high equal, low at least
    m.d.sync += halves.eq(Cat(a[k:] > b[k:], a[k:] == b[k:], a[:k] >= b[:k]))
    return halves[0] | (halves[1] & halves[2])


def adder_tree(m: Module, terms: list[Value], name: str, width: int) -> tuple[Value, int]:
    """Registered binary adder tree: one register per level, so no path holds more than one adder.

    Returns the sum and its latency in clocks (``ceil(log2(len(terms)))``, at least 1: a single term is
    still registered once so every caller sees a registered result).  All nodes live in one signal (an
    array), which is the same hardware and far fewer signals for the simulator to update.
    """
    sizes = []
    n = len(terms)
    while n > 1 or not sizes:
        n = (n + 1) // 2
        sizes.append(n)
    nodes = Signal(data.ArrayLayout(width, sum(sizes)), name=f"{name}_tree")
    level = list(terms)
    base = 0
    for size in sizes:
        nxt = []
        for k in range(size):
            pair = level[2 * k : 2 * k + 2]
            m.d.sync += nodes[base + k].eq(pair[0] + pair[1] if len(pair) == 2 else pair[0])
            nxt.append(nodes[base + k])
        level = nxt
        base += size
    return level[0], len(sizes)


def lut_product_terms(a: Value, b: Value) -> list[Value]:
    """Partial products of ``a * b`` (one per bit of ``b``), for a multiplier built from LUTs.

    The pipeline's DSP budget (16 MULT18X18D at 15 taps) goes entirely to the two blur passes, so the
    intensity weights and the centroid's ``w * index`` are shift-and-add: written as muxes and adds, yosys
    never sees a ``$mul`` and keeps them out of the DSP blocks.
    """
    return [Mux(b[i], a << i, 0) for i in range(len(b))]


class Latch:
    """Per-frame copies of a configuration value for the pipeline levels that use it.

    The copy for level ``k`` is loaded from the config port when the start-of-frame token is at level
    ``k - 1``, so tokens of the previous frame still deeper in the stage keep the previous frame's values.
    Contract: the config port holds the frame's value from the cycle its start-of-frame token enters the
    stage until that token has left it (the pipeline's framer holds its frame config long enough).
    """

    def __init__(self, m: Module, config: Value, valid: list[Value], first: list[Value], name: str):
        self._m, self._cfg, self._valid, self._first, self._name = m, config, valid, first, name
        self._copies: dict[int, Value] = {}

    def at(self, level: int) -> Value:
        """The copy valid for the token at ``level`` (``level >= 1``)."""
        assert level >= 1
        if level not in self._copies:
            reg = Signal(self._cfg.shape(), name=f"{self._name}_cfg{level}")
            with self._m.If(self._valid[level - 1] & self._first[level - 1]):
                self._m.d.sync += reg.eq(self._cfg)
            self._copies[level] = reg
        return self._copies[level]


def clamp_u8(value: Value) -> Value:
    """``min(255, value)`` for an unsigned value."""
    return Mux(value[8:].any(), 255, value[:8]) if len(value) > 8 else value


def ushape(n: int) -> Shape:
    return unsigned(n)
