"""Simple dual-port RAM with a registered output: read data 2 clocks after the address.

In simulation (and for any platform) it is an :class:`amaranth.lib.memory.Memory` with a synchronous read
port plus one register.  For ECP5 (an Amaranth ECP5 platform, or the marker object :mod:`plazer.build.synthesis`
passes) it is DP16KD primitives with ``REGMODE_B = "OUTREG"``: the
block RAM's own output register.  yosys's automatic DP16KD mapping cannot absorb a register, and the
unregistered DP16KD clock-to-out (5.8 ns at speed 6) alone nearly fills a 150 MHz cycle.
"""

from __future__ import annotations

from amaranth.hdl import Cat, ClockSignal, Const, Elaboratable, Instance, Module, Signal
from amaranth.lib.memory import Memory

__all__ = ["BlockRAM", "use_ecp5_primitives"]


def use_ecp5_primitives(platform: object) -> bool:
    """Whether to instantiate ECP5 primitives: the synthesis marker, or any Amaranth ECP5 platform (a board
    build such as amaranth-boards' ULX3S gets the registered block RAMs and DSPs too)."""
    return bool(getattr(platform, "ecp5_dp16kd_outreg", False)) or getattr(platform, "family", None) == "ecp5"


def _mode(depth: int) -> tuple[int, int]:
    """(data width, address LSB offset) of the narrowest-enough DP16KD configuration for ``depth``."""
    for width, abits in ((18, 10), (9, 11), (4, 12), (2, 13), (1, 14)):
        if depth <= 1 << abits:
            return width, 14 - abits
    raise ValueError(f"depth {depth} exceeds one DP16KD column (16384)")


class BlockRAM(Elaboratable):
    """``width`` x ``depth`` RAM: write port (``waddr``, ``wdata``, ``we``), read port (``raddr`` -> ``rdata``
    two clocks later).  A read and a write of the same address in the same clock are not allowed."""

    READ_LATENCY = 2

    def __init__(self, width: int, depth: int, name: str = "ram"):
        self.width, self.depth, self.name = width, depth, name
        abits = max(1, (depth - 1).bit_length())
        self.raddr = Signal(abits, name=f"{name}_raddr")
        self.rdata = Signal(width, name=f"{name}_rdata")
        self.waddr = Signal(abits, name=f"{name}_waddr")
        self.wdata = Signal(width, name=f"{name}_wdata")
        self.we = Signal(name=f"{name}_we")

    def elaborate(self, platform: object) -> Module:
        m = Module()
        if use_ecp5_primitives(platform):
            self._dp16kd(m)
            return m
        m.submodules.mem = mem = Memory(shape=self.width, depth=self.depth, init=[])
        rd, wr = mem.read_port(), mem.write_port()
        m.d.comb += [rd.addr.eq(self.raddr), wr.addr.eq(self.waddr), wr.data.eq(self.wdata), wr.en.eq(self.we)]
        m.d.sync += self.rdata.eq(rd.data)
        return m

    def _dp16kd(self, m: Module) -> None:
        tile_w, lsb = _mode(self.depth)
        n = -(-self.width // tile_w)
        wdata = Cat(self.wdata, Const(0, n * tile_w - self.width))
        rdata = Signal(n * tile_w)
        m.d.comb += self.rdata.eq(rdata[: self.width])
        abits = 14 - lsb

        def addr_pins(prefix: str, addr: Signal, be: bool) -> dict:
            full = Cat(Const(0, lsb), addr, Const(0, max(0, abits - len(addr))))[:14]
            pins = {f"i_{prefix}{i}": full[i] for i in range(14)}
            if be:  # 18-bit mode: the two lowest address pins are the write byte enables
                pins[f"i_{prefix}0"] = Const(1, 1)
                pins[f"i_{prefix}1"] = Const(1, 1)
            return pins

        for t in range(n):
            di = wdata[t * tile_w : (t + 1) * tile_w]
            do = rdata[t * tile_w : (t + 1) * tile_w]
            pins = {
                "p_DATA_WIDTH_A": tile_w, "p_DATA_WIDTH_B": tile_w,
                "p_REGMODE_A": "NOREG", "p_REGMODE_B": "OUTREG",
                "p_WRITEMODE_A": "NORMAL", "p_WRITEMODE_B": "NORMAL",
                "p_CSDECODE_A": "0b000", "p_CSDECODE_B": "0b000",
                "p_RESETMODE": "SYNC", "p_ASYNC_RESET_RELEASE": "SYNC", "p_GSR": "DISABLED",
                "i_CLKA": ClockSignal(), "i_CEA": Const(1, 1), "i_OCEA": Const(1, 1), "i_WEA": self.we,
                "i_RSTA": Const(0, 1), "i_CSA0": Const(0, 1), "i_CSA1": Const(0, 1), "i_CSA2": Const(0, 1),
                "i_CLKB": ClockSignal(), "i_CEB": Const(1, 1), "i_OCEB": Const(1, 1), "i_WEB": Const(0, 1),
                "i_RSTB": Const(0, 1), "i_CSB0": Const(0, 1), "i_CSB1": Const(0, 1), "i_CSB2": Const(0, 1),
            }
            pins.update(addr_pins("ADA", self.waddr, tile_w == 18))
            pins.update(addr_pins("ADB", self.raddr, False))
            for i in range(18):
                pins[f"i_DIA{i}"] = di[i] if i < tile_w else Const(0, 1)
                pins[f"i_DIB{i}"] = Const(0, 1)
                if i < tile_w:
                    pins[f"o_DOB{i}"] = do[i]
            m.submodules[f"{self.name}_bram{t}"] = Instance("DP16KD", **pins)
