"""The CSR bank, elaborated from :data:`plazer.regmap.REGMAP` (nothing here names a register).

Ports, one per field (``reg_field`` in lower case, or just ``reg`` for a register whose only field is
``VALUE``):

- RW: ``Out`` the stored value.  PULSE: ``Out(1)`` strobe in the cycle of a write with the bit set.
- RO with a fixed reset value (ID, VERSION): a constant, no port.  Other RO: ``In`` driven by the SoC.
- W1C: ``Out`` the sticky value, ``In`` ``*_set`` (hardware set, wins over a clear), ``*_clr`` (hardware
  clear) and ``Out`` ``*_wclr`` (the bus cleared it this cycle, to pass the clear on to a sub-block).
- WO data port: ``Out`` data and ``Out(1)`` ``*_we`` strobe.

Bus timing (Wishbone B4 classic, docs/architecture.md): writes are acknowledged in the cycle they are presented,
so back-to-back writes run at one per clock; reads return registered data one cycle later (one wait state), which
keeps the read multiplexer out of the master's timing path.  Holes in the map terminate with ``err`` at once and
pulse ``unmapped``.  ``busy`` locks the fields marked locked: a write that would change one is dropped for that
field and pulses ``busy_write``.
"""

from __future__ import annotations

from amaranth import Cat, Const, Module, Mux, Signal
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

from plazer.regmap import CSR_BYTES, REGMAP, UNMAPPED_VALUE, Access, Field, Register, RegisterMap

from .bus import Signature as BusSignature

__all__ = ["CSRBank", "port_name", "CSR_ADDR_WIDTH"]

CSR_ADDR_WIDTH = (CSR_BYTES // 4 - 1).bit_length()  # 9


def port_name(reg: Register, fld: Field) -> str:
    if len(reg.fields) == 1 and fld.name in ("VALUE", "DATA") and fld.access is not Access.WO:
        return reg.name.lower()
    return f"{reg.name}_{fld.name}".lower()


def _is_const(fld: Field) -> bool:
    return fld.access is Access.RO and fld.reset is not None


class CSRBank(wiring.Component):
    def __init__(self, regmap: RegisterMap = REGMAP) -> None:
        self.regmap = regmap
        members: dict[str, object] = {
            "bus": In(BusSignature(CSR_ADDR_WIDTH)),
            "busy": In(1),
            "busy_write": Out(1),
            "unmapped": Out(1),
        }
        for r in regmap.registers:
            for f in r.fields:
                n = port_name(r, f)
                if f.access is Access.RW:
                    members[n] = Out(f.width, init=f.reset)
                elif f.access is Access.PULSE:
                    members[n] = Out(1)
                elif f.access is Access.RO and not _is_const(f):
                    members[n] = In(f.width)
                elif f.access is Access.W1C:
                    members[n] = Out(f.width, init=f.reset)
                    members[n + "_set"] = In(f.width)
                    members[n + "_clr"] = In(f.width)
                    members[n + "_wclr"] = Out(f.width)
                elif f.access is Access.WO:
                    members[n] = Out(32)
                    members[n + "_we"] = Out(1)
        super().__init__(members)

    def elaborate(self, platform: object) -> Module:
        m = Module()
        bus = self.bus
        word = bus.adr
        req = bus.cyc & bus.stb
        ack_r = Signal()  # read acknowledge, registered
        dat_r = Signal(32)

        hits = {}
        for r in self.regmap.registers:
            hit = Signal(name=f"hit_{r.name.lower()}")
            m.d.comb += hit.eq(word == r.offset // 4)
            hits[r.name] = hit
        mapped = Signal()
        m.d.comb += mapped.eq(Cat(*hits.values()).any())

        write = req & bus.we & mapped
        m.d.comb += [
            bus.ack.eq(write | ack_r),
            bus.err.eq(req & ~mapped),
            bus.dat_r.eq(Mux(mapped, dat_r, UNMAPPED_VALUE)),
            self.unmapped.eq(req & ~mapped),
        ]
        m.d.sync += ack_r.eq(req & ~bus.we & mapped & ~ack_r)

        # Read multiplexer, sampled into dat_r when the read is accepted.
        read_value = Signal(32)
        with m.Switch(word):
            for r in self.regmap.registers:
                with m.Case(r.offset // 4):
                    m.d.comb += read_value.eq(self._read_value(r))
            with m.Default():
                m.d.comb += read_value.eq(UNMAPPED_VALUE)
        with m.If(req & ~bus.we & ~ack_r):
            m.d.sync += dat_r.eq(read_value)

        busy_write = Signal()
        blocked = []
        for r in self.regmap.registers:
            wr = Signal(name=f"wr_{r.name.lower()}")
            m.d.comb += wr.eq(write & hits[r.name])
            for f in r.fields:
                n = port_name(r, f)
                value = bus.dat_w[f.lsb:f.lsb + f.width]
                if f.access is Access.RW:
                    port = getattr(self, n)
                    if f.locked:
                        block = Signal(name=f"block_{n}")
                        m.d.comb += block.eq(wr & self.busy & (value != port))
                        blocked.append(block)
                        with m.If(wr & ~block):
                            m.d.sync += port.eq(value)
                    else:
                        with m.If(wr):
                            m.d.sync += port.eq(value)
                elif f.access is Access.PULSE:
                    m.d.comb += getattr(self, n).eq(wr & value[0])
                elif f.access is Access.W1C:
                    port = getattr(self, n)
                    clear = Signal(f.width, name=f"w1c_{n}")
                    m.d.comb += clear.eq(Cat(wr & value[i] for i in range(f.width)))
                    m.d.comb += getattr(self, n + "_wclr").eq(clear)
                    m.d.sync += port.eq((port & ~(clear | getattr(self, n + "_clr"))) | getattr(self, n + "_set"))
                elif f.access is Access.WO:
                    m.d.comb += [getattr(self, n).eq(bus.dat_w), getattr(self, n + "_we").eq(wr)]
        m.d.comb += busy_write.eq(Cat(*blocked).any() if blocked else 0)
        m.d.comb += self.busy_write.eq(busy_write)
        return m

    def _read_value(self, r: Register) -> object:
        parts = []
        pos = 0
        for f in sorted(r.fields, key=lambda f: f.lsb):
            if f.lsb > pos:
                parts.append(Const(0, f.lsb - pos))
            if f.access in (Access.PULSE, Access.WO):
                parts.append(Const(0, f.width))
            elif _is_const(f):
                parts.append(Const(f.reset, f.width))
            else:
                parts.append(getattr(self, port_name(r, f)))
            pos = f.lsb + f.width
        return Cat(*parts)
