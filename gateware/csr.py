"""The CSR bank, elaborated from :data:`plazer.regmap.REGMAP` (nothing here names a register).

Ports, one per field (``reg_field`` in lower case, or just ``reg`` for a register whose only field is
``VALUE``):

- RW: ``Out`` the stored value.  PULSE: ``Out(1)`` strobe in the cycle of a write with the bit set.
- RO with a fixed reset value (ID, VERSION): a constant, no port.  Other RO: ``In`` driven by the SoC.
- W1C: ``Out`` the sticky value, ``In`` ``*_set`` (hardware set, wins over a clear), ``*_clr`` (hardware
  clear) and ``Out`` ``*_wclr`` (one cycle after the bus cleared it, to pass the clear on to a sub-block).
- WO data port: ``Out`` data and ``Out(1)`` ``*_we`` strobe.

Bus timing (Wishbone B4 classic, docs/architecture.md): writes are acknowledged in the cycle they are presented,
so back-to-back writes run at one per clock; reads return registered data one cycle later (one wait state), which
keeps the read multiplexer out of the master's timing path.  Holes in the map terminate with ``err`` at once and
pulse ``unmapped``.  ``busy`` locks the fields marked locked: a write that would change one is dropped for that
field and pulses ``busy_write`` (one cycle later).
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
    def __init__(self, regmap: RegisterMap = REGMAP, constants: dict[str, int] | None = None) -> None:
        """``constants``: RO ports (by port name) whose value is fixed at elaboration, e.g. the capabilities."""
        self.regmap = regmap
        self.constants = dict(constants or {})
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
                    if n not in self.constants:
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
        # Only what must answer within the cycle is combinational (acknowledge, strobes, the data port); every
        # register update and the read multiplexer are in the sync domain.  Besides keeping the read mux out
        # of the bus timing path, this makes the bank cheap in Amaranth's simulator, which re-evaluates a
        # module's whole combinational logic whenever any signal it reads changes.
        m = Module()
        bus = self.bus
        word = bus.adr
        req = bus.cyc & bus.stb
        ack_r = Signal()  # read acknowledge, registered
        dat_r = Signal(32)
        regs = self.regmap.registers

        mapped = Signal()
        with m.Switch(word):
            with m.Case(*(r.offset // 4 for r in regs)):
                m.d.comb += mapped.eq(1)
        write = Signal()
        m.d.comb += [
            write.eq(req & bus.we & mapped),
            bus.ack.eq(write | ack_r),
            bus.err.eq(req & ~mapped),
            bus.dat_r.eq(Mux(mapped, dat_r, UNMAPPED_VALUE)),
            self.unmapped.eq(req & ~mapped),
        ]
        m.d.sync += ack_r.eq(req & ~bus.we & mapped & ~ack_r)

        # Strobes and the data port: combinational, so they act in the cycle of the write (a read right after
        # a START already sees BUSY; a FIFO level read right after a burst already counts its last word).
        for r in regs:
            comb_fields = [f for f in r.fields if f.access in (Access.PULSE, Access.WO)]
            if not comb_fields:
                continue
            wr = Signal(name=f"wr_{r.name.lower()}")
            m.d.comb += wr.eq(write & (word == r.offset // 4))
            for f in comb_fields:
                n = port_name(r, f)
                if f.access is Access.PULSE:
                    m.d.comb += getattr(self, n).eq(wr & bus.dat_w[f.lsb])
                else:
                    m.d.comb += [getattr(self, n).eq(bus.dat_w), getattr(self, n + "_we").eq(wr)]

        # Sticky fields: hardware set wins over any clear in the same cycle.
        for r in regs:
            for f in r.fields:
                if f.access is Access.W1C:
                    n = port_name(r, f)
                    port = getattr(self, n)
                    m.d.sync += [port.eq((port & ~getattr(self, n + "_clr")) | getattr(self, n + "_set")),
                                 getattr(self, n + "_wclr").eq(0)]
        m.d.sync += self.busy_write.eq(0)

        with m.If(write):
            with m.Switch(word):
                for r in regs:
                    with m.Case(r.offset // 4):
                        for f in r.fields:
                            n = port_name(r, f)
                            value = bus.dat_w[f.lsb:f.lsb + f.width]
                            if f.access is Access.RW:
                                port = getattr(self, n)
                                if f.locked:
                                    with m.If(self.busy & (value != port)):
                                        m.d.sync += self.busy_write.eq(1)
                                    with m.Else():
                                        m.d.sync += port.eq(value)
                                else:
                                    m.d.sync += port.eq(value)
                            elif f.access is Access.W1C:
                                port = getattr(self, n)
                                hw_clr, hw_set = getattr(self, n + "_clr"), getattr(self, n + "_set")
                                m.d.sync += [port.eq((port & ~(value | hw_clr)) | hw_set),
                                             getattr(self, n + "_wclr").eq(value)]

        with m.If(req & ~bus.we & ~ack_r):
            with m.Switch(word):
                for r in regs:
                    with m.Case(r.offset // 4):
                        m.d.sync += dat_r.eq(self._read_value(r))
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
            elif port_name(r, f) in self.constants:
                parts.append(Const(self.constants[port_name(r, f)], f.width))
            else:
                parts.append(getattr(self, port_name(r, f)))
            pos = f.lsb + f.width
        return Cat(*parts)
