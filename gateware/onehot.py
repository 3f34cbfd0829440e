"""A state machine with one flip-flop per state, for control logic that sits in front of a clock budget.

Amaranth's ``m.FSM`` numbers its states in binary, and yosys's ``fsm`` pass leaves a state register that has
an initial value as it is (every Amaranth signal has one), so each "in state X" is a compare of all the state
bits, and it stands in front of every decision made in that state: in the UART bridge those compares were at
the start of each of its paths over 150 MHz.  With :class:`OneHotFSM` "in state X" is one flip-flop, and a
decision in it is that flip-flop ANDed with the decision's own inputs.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from amaranth import Module, Signal, Value
from amaranth.lib import data

__all__ = ["OneHotFSM"]


class OneHotFSM:
    """``with fsm.state("x"):`` and ``fsm.next = "y"`` as with ``m.FSM``; the first state is the initial one.

    The state blocks are separate ``If`` statements, not one ``If``/``Elif`` chain: exactly one state flip-flop
    is set, so a chain would only add a priority decision in front of each state's logic.

    Unlike ``m.FSM``, where the last ``m.next`` written wins, the transitions one state makes must exclude each
    other (``If``/``Elif``/``Else``, or conditions that cannot hold together): each sets its target's flip-flop
    and clears the state's own and nothing else, so that a state's next value depends on the transitions into
    and out of it only.  Two taken at once would leave two states set.
    """

    def __init__(self, m: Module, states: list[str], name: str) -> None:
        self._m, self._name = m, name
        self.states = Signal(data.StructLayout({s: 1 for s in states}), init={states[0]: 1}, name=name)
        self._here: str | None = None

    def ongoing(self, name: str) -> Value:
        """High while in state ``name`` (its flip-flop)."""
        if name not in self.states.shape().members:
            raise ValueError(f"no state {name!r} in {self._name}")
        return self.states[name]

    @contextmanager
    def state(self, name: str) -> Iterator[None]:
        """The logic of state ``name``."""
        if self._here is not None:
            raise SyntaxError(f"state {name!r} inside state {self._here!r}")
        with self._m.If(self.ongoing(name)):
            self._here = name
            try:
                yield
            finally:
                self._here = None

    @property
    def next(self) -> None:
        raise AttributeError("fsm.next can only be assigned")

    @next.setter
    def next(self, name: str) -> None:
        """From the state whose block this is written in to ``name``, at the next clock edge."""
        if self._here is None:
            raise SyntaxError("fsm.next outside a state")
        if name != self._here:
            self._m.d.sync += [self.ongoing(self._here).eq(0), self.ongoing(name).eq(1)]
