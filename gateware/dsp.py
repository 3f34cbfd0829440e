"""Registered unsigned multiply: ``p = a * b`` two clocks after ``a`` and ``b`` are presented.

In simulation (and for any platform) the operands and the product are fabric registers.  For ECP5 synthesis
(the platform marker :class:`plazer.build.toolchain.ECP5Target`) it is one MULT18X18D with its input and
output registers enabled: yosys's DSP inference uses the multiplier combinationally, and its 3.9 ns plus the
routes into and out of the DSP column took 8 ns, more than a 150 MHz cycle.
"""

from __future__ import annotations

from amaranth.hdl import ClockSignal, Const, Module, Signal, Value

__all__ = ["registered_multiply"]

LATENCY = 2


def registered_multiply(m: Module, a: Value, b: Value, width: int, name: str, platform: object) -> Signal:
    """``a * b`` (unsigned, each at most 18 bits) as a ``width``-bit signal valid ``LATENCY`` clocks later."""
    assert len(a) <= 18 and len(b) <= 18
    p = Signal(width, name=f"{name}_p")
    from .bram import use_ecp5_primitives

    if use_ecp5_primitives(platform):
        out = Signal(36, name=f"{name}_dsp")
        pins = {
            "p_REG_INPUTA_CLK": "CLK0", "p_REG_INPUTB_CLK": "CLK0", "p_REG_OUTPUT_CLK": "CLK0",
            "p_REG_INPUTC_CLK": "NONE", "p_REG_PIPELINE_CLK": "NONE",
            "p_REG_INPUTA_CE": "CE0", "p_REG_INPUTB_CE": "CE0", "p_REG_OUTPUT_CE": "CE0",
            "p_REG_INPUTA_RST": "RST0", "p_REG_INPUTB_RST": "RST0", "p_REG_OUTPUT_RST": "RST0",
            "p_GSR": "DISABLED", "p_RESETMODE": "SYNC", "p_SOURCEB_MODE": "B_SHIFT", "p_MULT_BYPASS": "DISABLED",
            "i_CLK0": ClockSignal(), "i_CE0": Const(1, 1), "i_RST0": Const(0, 1),
            "i_SIGNEDA": Const(0, 1), "i_SIGNEDB": Const(0, 1), "i_SOURCEA": Const(0, 1), "i_SOURCEB": Const(0, 1),
        }
        for i in range(18):
            pins[f"i_A{i}"] = a[i] if i < len(a) else Const(0, 1)
            pins[f"i_B{i}"] = b[i] if i < len(b) else Const(0, 1)
            pins[f"i_C{i}"] = Const(0, 1)
        for i in range(36):
            pins[f"o_P{i}"] = out[i]
        m.submodules[f"{name}_mult"] = Instance_("MULT18X18D", **pins)
        m.d.comb += p.eq(out[:width])
        return p
    ra = Signal(len(a), name=f"{name}_a")
    rb = Signal(len(b), name=f"{name}_b")
    m.d.sync += [ra.eq(a), rb.eq(b), p.eq(ra * rb)]
    return p


def Instance_(*args: object, **kwargs: object) -> object:  # noqa: N802 - thin alias, imported lazily
    from amaranth.hdl import Instance

    return Instance(*args, **kwargs)
