"""OneHotFSM: the transitions of ``m.FSM`` with one flip-flop per state."""

from __future__ import annotations

import pytest
from amaranth import Fragment, Module, Signal
from amaranth.sim import Simulator
from plazer.gateware.onehot import OneHotFSM


def test_states_move_as_written_with_exactly_one_set() -> None:
    m = Module()
    go, back = Signal(), Signal()
    fsm = OneHotFSM(m, ["a", "b", "c"], name="fsm")
    with fsm.state("a"):
        with m.If(go):
            fsm.next = "b"
    with fsm.state("b"):
        fsm.next = "c"
    with fsm.state("c"):
        with m.If(back):
            fsm.next = "a"
        with m.Elif(go):
            fsm.next = "c"  # staying is no transition
    seen = []

    async def bench(ctx: object) -> None:
        for g, b in [(0, 0), (1, 0), (0, 0), (1, 0), (0, 1), (0, 0)]:
            ctx.set(go, g)
            ctx.set(back, b)
            seen.append(ctx.get(fsm.states.as_value()))
            await ctx.tick()

    sim = Simulator(m)
    sim.add_clock(1e-6)
    sim.add_testbench(bench)
    sim.run()
    # a, a (go at the edge) -> b -> c, c (go: stays), c (back) -> a
    assert seen == [0b001, 0b001, 0b010, 0b100, 0b100, 0b001]


def test_misuse_is_refused_while_elaborating() -> None:
    m = Module()
    fsm = OneHotFSM(m, ["a", "b"], name="fsm")
    with pytest.raises(SyntaxError):
        fsm.next = "b"
    with pytest.raises(SyntaxError), fsm.state("a"), fsm.state("b"):
        pass
    with fsm.state("a"), pytest.raises(ValueError, match="no state 'nowhere'"):
        fsm.next = "nowhere"
    Fragment.get(m, None)  # what was written still elaborates
