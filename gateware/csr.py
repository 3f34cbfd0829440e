"""The CSR bank, elaborated from :data:`plazer.regmap.REGMAP` (nothing here names a register).

Every register is a member of the bank named after it, and every field a member of that, so the SoC reaches
them by attribute: ``bank.errors.fifo_overflow.set``, ``bank.ctrl.weight_mode.data``.  A register whose only
field is its value (``Register.single``: THRESHOLD, COEF0, PIXEL, ...) is that field: ``bank.threshold.data``.
What a field offers depends on its access:

- RW: ``data`` (out) the stored value, in the field's shape (an enum field is enum-shaped).
- RO: ``data`` (in) driven by the SoC; no member when the map gives a constant (ID, VERSION) or the SoC
  passes one at elaboration (``constants={REGMAP.fifo_depth.value: 512}``; the capabilities of the map's
  build, CAPS and PIPE_CAPS, are constants already).
- W1C: ``data`` (out) the sticky value; ``set`` (in, wins over any clear in the same cycle); ``clr`` (in, a
  hardware clear); ``cleared`` (out, one cycle after the bus cleared bits, to pass the clear on).
- PULSE: ``strobe`` (out) in the cycle of a write with the bit set.
- WO data port: ``data`` (out) and ``strobe`` (out) in the cycle of each write.

A register of W1C fields only (ERRORS) also has ``any`` (out): the OR of its flags.  Bank-wide members:
``busy`` (in) locks the fields marked locked, ``busy_write`` pulses when a write to a locked field was dropped,
``bad_value`` pulses when a write was refused because it did not fit (``Register.accepts``), ``unmapped``
pulses on an access to a hole.

Bus timing (Wishbone B4 classic, docs/architecture.md): writes are acknowledged in the cycle they are presented,
so back-to-back writes run at one per clock, and act one clock later (registers, strobes and the data port, all
from flip-flops); reads sample the registers two clocks after they are presented and return registered data one
clock after that (three wait states), which keeps the read multiplexer between flip-flops and orders every read
after the effects the SoC registers once after a write.  Holes in the map terminate with ``err`` at once.
``bad_value`` and ``unmapped`` come one clock after the access, ``busy_write`` two.

A ``registered`` bank (a fast clock behind a master that does not need a word per clock, such as the ULX3S's
serial bridge) decodes each access in a clock of its own: the address decode and the value checks go into
flip-flops in the clock the access is presented, and the answer (``ack``, or ``err`` for a hole) comes from
them a clock later; from the answer on everything is as above, and a read still takes three wait states (it
skips the clock in which the address would be caught).  Writes then take two clocks each.
"""

from __future__ import annotations

import functools
import operator

from amaranth import Cat, Const, Module, Signal
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

from plazer.regmap import CSR_BYTES, REGMAP, UNMAPPED_VALUE, Access, Field, Register, RegisterMap

from .bus import Signature as BusSignature

__all__ = ["CSRBank", "CSR_ADDR_WIDTH", "field_signature", "register_signature", "capabilities"]

CSR_ADDR_WIDTH = (CSR_BYTES // 4 - 1).bit_length()  # 9


def capabilities(rm: RegisterMap) -> dict[Field, int]:
    """What CAPS and PIPE_CAPS read on a bitstream of the map's build."""
    b, g = rm.build, rm.build.geometry
    return {rm.caps.max_width: g.max_width, rm.caps.max_height: g.max_height, rm.pipe_caps.taps: b.taps,
            rm.pipe_caps.windows: b.windows, rm.pipe_caps.pos_frac_bits: g.pos_frac_bits,
            rm.pipe_caps.camera: int(b.camera), rm.pipe_caps.background: int(b.background),
            rm.pipe_caps.packets: int(b.packets)}


def field_signature(f: Field) -> wiring.Signature | None:
    """The members one field offers the SoC (directions as seen from the bank); None for a constant."""
    if f.access is Access.RW:
        return wiring.Signature({"data": Out(f.shape, init=f.reset)})
    if f.access is Access.RO:
        return None if f.reset is not None else wiring.Signature({"data": In(f.shape)})
    if f.access is Access.W1C:
        return wiring.Signature({"data": Out(f.shape, init=f.reset), "set": In(f.shape), "clr": In(f.shape),
                                 "cleared": Out(f.shape)})
    if f.access is Access.PULSE:
        return wiring.Signature({"strobe": Out(1)})
    return wiring.Signature({"data": Out(f.width), "strobe": Out(1)})  # WO


def register_signature(r: Register, constants: frozenset = frozenset()) -> wiring.Signature | None:
    """The members of one register: its fields' (by field name), ``any`` for W1C-only registers; None if
    the register has nothing to connect (constants only)."""
    sigs = {f.attr: field_signature(f) for f in r.fields if f not in constants}
    sigs = {k: v for k, v in sigs.items() if v is not None}
    if r.single:
        return next(iter(sigs.values()), None)
    if not sigs:
        return None
    members = {k: Out(v) for k, v in sigs.items()}
    if all(f.access is Access.W1C for f in r.fields):
        members["any"] = Out(1)
    return wiring.Signature(members)


class CSRBank(wiring.Component):
    def __init__(self, regmap: RegisterMap = REGMAP, constants: dict[Field, int] | None = None, *,
                 registered: bool = False) -> None:
        """``constants``: RO fields whose value is fixed at elaboration, by field; the capabilities of the
        map's build (CAPS, PIPE_CAPS) are constants already.  ``registered``: decode every access in a clock
        of its own and answer it from flip-flops (see the module's "Bus timing")."""
        self.regmap = regmap
        self.registered = registered
        self.constants = {**capabilities(regmap), **(constants or {})}
        for f, v in self.constants.items():
            if f.access is not Access.RO or not 0 <= v <= f.max:
                raise ValueError(f"constant {f!r} = {v} is not an RO value that fits")
        members: dict[str, object] = {
            "bus": In(BusSignature(CSR_ADDR_WIDTH)),
            "busy": In(1),
            "busy_write": Out(1),
            "bad_value": Out(1),
            "unmapped": Out(1),
        }
        for r in regmap.registers:
            sig = register_signature(r, frozenset(self.constants))
            if sig is not None:
                members[r.attr] = Out(sig)
        super().__init__(members)

    def field(self, f: Field) -> object:
        """The bank's members of one field (for code that iterates the map rather than naming fields)."""
        reg = getattr(self, f.register.attr)
        return reg if f.register.single else getattr(reg, f.attr)

    def elaborate(self, platform: object) -> Module:
        # Only what must answer within the cycle is combinational (acknowledge, error); every register update,
        # strobe and the read multiplexer start at flip-flops.  Besides keeping the read mux out
        # of the bus timing path, this makes the bank cheap in Amaranth's simulator, which re-evaluates a
        # module's whole combinational logic whenever any signal it reads changes.
        m = Module()
        bus = self.bus
        word = bus.adr
        req = bus.cyc & bus.stb
        ack_r = Signal()  # read acknowledge, registered
        # Outside a read's last clock the read data holds the unmapped value, which is what an access to a
        # hole (answered with ``err`` at once) returns: no multiplexer behind the address decode.
        dat_r = Signal(32, init=UNMAPPED_VALUE)
        regs = self.regmap.registers

        # The access's decode: which register (one-hot), whether the address is mapped, whether the write's
        # value fits (per checked register and in parallel with the address decode: each register's write
        # select takes only its own check, one AND after the decode, so no multiplexer of the checks is on
        # the write path), and ``decided``: the clock the access is answered (a write) or its read begins.
        hits = Cat(word == r.offset // 4 for r in regs)
        fits_of = {r: self._fits(r, bus.dat_w) for r in regs if r.checked}
        mapped = hits.any()
        phase = Signal(range(4))  # reads: 0 idle, 1 address caught, 2 sample, 3 data registered (ack)
        decided = Signal()
        if self.registered:
            # The decode is caught in every idle clock, so the clock after an access is presented answers
            # it from flip-flops alone: the bus answer (``ack``, ``err``) and every register's write select
            # are then an AND of flip-flops, and the address decode has a clock to itself.
            caught = Signal()  # the decode below is the one of the access on the bus
            hit_q = Signal(len(regs))
            mapped_q, we_q = Signal(), Signal()
            fits_q = {r: Signal(name=f"fits_{r.attr}") for r in fits_of}
            idle = ~caught & (phase == 0)
            with m.If(idle):
                m.d.sync += [hit_q.eq(hits), mapped_q.eq(mapped), we_q.eq(bus.we),
                             *(fits_q[r].eq(v) for r, v in fits_of.items())]
            m.d.sync += caught.eq(req & idle)
            # ``caught`` is only ever set by a request the master holds until it is answered
            m.d.comb += decided.eq(caught)
            hits, mapped, we, fits_of = hit_q, mapped_q, we_q, fits_q
        else:
            for r, v in list(fits_of.items()):
                fits_of[r] = Signal(name=f"fits_{r.attr}")
                m.d.comb += fits_of[r].eq(v)
            m.d.comb += decided.eq(req & (phase == 0))
            we = bus.we
        write = Signal()
        m.d.comb += [
            write.eq(decided & we & mapped),
            bus.ack.eq(write | ack_r),
            bus.err.eq(decided & ~mapped),
            bus.dat_r.eq(dat_r),
        ]
        m.d.sync += self.unmapped.eq(decided & ~mapped)

        # A write is caught in the clock it is answered and acts in the next, from flip-flops: per register
        # whether it was written with a value that fits (one-hot) or refused, and the data.  The bus cycle
        # then ends at the address decode and the value checks, and every register's enable, the strobes and
        # the data port start at a flip-flop (the ECP5 build's 150 MHz target).
        chosen = {r: Signal(name=f"chosen_{r.attr}") for r in regs}  # written, the value fits
        refused = {r: Signal(name=f"refused_{r.attr}") for r in regs if r.checked}
        value = Signal(32)
        m.d.sync += value.eq(bus.dat_w)
        for i, r in enumerate(regs):
            hit = write & hits[i]
            m.d.sync += chosen[r].eq(hit & fits_of.get(r, 1))
            if r in refused:
                m.d.sync += refused[r].eq(hit & ~fits_of[r])
        m.d.comb += self.bad_value.eq(Cat(*refused.values()).any() if refused else 0)

        # Strobes and the data port act with the write (the consumers register them once more: a read, which
        # samples the registers two clocks after it is presented, sees their effect).
        for r in regs:
            comb_fields = [f for f in r.fields if f.access in (Access.PULSE, Access.WO)]
            for f in comb_fields:
                port = self.field(f)
                if f.access is Access.PULSE:
                    m.d.comb += port.strobe.eq(chosen[r] & value[f.lsb])
                else:
                    m.d.comb += [port.data.eq(value), port.strobe.eq(chosen[r])]

        # Sticky fields: hardware set wins over any clear in the same cycle, and over the clear of a write in the
        # cycle that write was presented (the clear acts a clock later, and spares what was set meanwhile).
        self._set_before = {}
        for r in regs:
            w1c = [f for f in r.fields if f.access is Access.W1C]
            for f in w1c:
                p = self.field(f)
                self._set_before[f] = set_before = Signal.like(p.set, name=f"set_before_{r.attr}_{f.attr}")
                m.d.sync += [p.data.eq((p.data & ~p.clr) | p.set), p.cleared.eq(0), set_before.eq(p.set)]
            if w1c and hasattr(getattr(self, r.attr), "any"):
                m.d.comb += getattr(self, r.attr).any.eq(Cat(self.field(f).data for f in w1c).any())
        # ``busy_write`` in two halves, so no clock has both the lock and the value compares: in the clock a
        # write acts, per register that has locked fields, whether it met the lock and whether its value
        # differs from the stored one (which it is about to replace, or which a dropped write leaves as it
        # is), each into a flip-flop; in the next clock only their AND and the OR over the registers.
        caught_locked = []
        for r in regs:
            locked = [f for f in r.fields if f.access is Access.RW and f.locked]
            if not locked:
                continue
            hit = Signal(name=f"locked_{r.attr}")
            differs = Signal(name=f"differs_{r.attr}")
            m.d.sync += [
                hit.eq(self.busy & chosen[r]),
                differs.eq(Cat(value[f.lsb:f.lsb + f.width] != self.field(f).data for f in locked).any()),
            ]
            caught_locked.append(hit & differs)
        m.d.comb += self.busy_write.eq(Cat(*caught_locked).any() if caught_locked else 0)

        for r in regs:
            with m.If(chosen[r]):
                for f in r.fields:
                    self._write_field(m, f, value[f.lsb:f.lsb + f.width])

        # Reads: the registers are sampled through the read multiplexer two clocks after the read is
        # presented (so a read sees every effect of the writes before it, which act a clock after the bus
        # cycle and which the SoC registers once more, and the multiplexer runs from a flip-flop), the data
        # is registered and the read acknowledged in the clock after that.  The address is caught decoded
        # (one flip-flop per register: no enable from the decode), so the sampling clock has only the AND-OR
        # of the selected register's bits between flip-flops.  A registered bank caught it a clock earlier.
        rsel = Signal(len(regs))
        m.d.comb += ack_r.eq(phase == 3)
        with m.Switch(phase):
            with m.Case(0):
                m.d.sync += rsel.eq(hits)
                with m.If(decided & ~we & mapped):
                    m.d.sync += phase.eq(2 if self.registered else 1)
            with m.Case(1):
                m.d.sync += phase.eq(2)
            with m.Case(2):
                m.d.sync += [phase.eq(3),
                             dat_r.eq(functools.reduce(operator.or_, (rsel[i].replicate(32) & self._read_value(r)
                                                                       for i, r in enumerate(regs))))]
            with m.Case(3):
                m.d.sync += [phase.eq(0), dat_r.eq(UNMAPPED_VALUE)]
        return m

    @staticmethod
    def _fits(r: Register, dat_w: object) -> object:
        """``Register.accepts`` in hardware: no bit outside the fields, every writable field within its limit
        and, for an enum field, one of its members.  A register the build lacks fits nothing."""
        if r.refuses:
            return Const(0, 1)
        ok = [(dat_w & (~r.field_mask & 0xFFFFFFFF)) == 0]
        for f in r.fields:
            if not f.writable:
                continue
            v = dat_w[f.lsb:f.lsb + f.width]
            if f.limit < f.max:
                ok.append(v <= f.limit)
            if f.values is not None and len(set(f.values.values())) < (1 << f.width):
                ok.append(v.matches(*sorted(set(f.values.values()))))
        return Cat(*ok).all()

    def _write_field(self, m: Module, f: Field, value: object) -> None:
        if f.access is Access.RW:
            data = self.field(f).data
            if f.locked:
                with m.If(~self.busy | (value == data)):
                    m.d.sync += data.eq(value)
            else:
                m.d.sync += data.eq(value)
        elif f.access is Access.W1C:
            p = self.field(f)
            clear = value & ~self._set_before[f]
            m.d.sync += [p.data.eq((p.data & ~(clear | p.clr)) | p.set), p.cleared.eq(value)]

    def _read_value(self, r: Register) -> object:
        parts = []
        pos = 0
        for f in sorted(r.fields, key=lambda f: f.lsb):
            if f.lsb > pos:
                parts.append(Const(0, f.lsb - pos))
            if f.access in (Access.PULSE, Access.WO):
                parts.append(Const(0, f.width))
            elif f in self.constants:
                parts.append(Const(self.constants[f], f.width))
            elif f.access is Access.RO and f.reset is not None:
                parts.append(Const(f.reset, f.width))
            else:
                parts.append(self.field(f).data)
            pos = f.lsb + f.width
        return Cat(*parts)
