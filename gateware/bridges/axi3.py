"""AXI3 slave -> bridge transactions, for the Cyclone V HPS lightweight HPS-to-FPGA bridge.

The lightweight bridge is an AXI3 master with 32-bit data, a 21-bit byte address (a 2 MiB window at
0xFF200000 seen from the ARM), 12-bit IDs and 4-bit burst lengths.  This slave handles one transaction at a
time (it deasserts AWREADY/ARREADY while busy, which AXI permits), which needs no ID tracking or reordering and
is plenty for register accesses and pixel pushes; FIXED, INCR and WRAP bursts of up to 16 beats are followed
beat by beat, narrow transfers through WSTRB.

Why errors answer OKAY by default: a SLVERR/DECERR response to an ARM load is an external abort (a kernel oops
or SIGBUS in user space), while the SoC already defines what an unmapped access does (reads
``UNMAPPED_VALUE``, sets the sticky ERRORS.UNMAPPED flag).  ``slverr=True`` reports them on the bus instead.
"""

from __future__ import annotations

from amaranth import Module, Mux, Signal
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

from .txn import BurstIssuer, Step, TxnSignature

__all__ = ["AXI3Signature", "AXI3ToTxn", "BURST_FIXED", "BURST_INCR", "BURST_WRAP"]

BURST_FIXED, BURST_INCR, BURST_WRAP = (int(s.value) for s in (Step.FIXED, Step.INCR, Step.WRAP))
RESP_OKAY, RESP_SLVERR = 0, 2


class AXI3Signature(wiring.Signature):
    """Master view of an AXI3 port, flat member names as on Quartus's HPS interface atoms (``awaddr``, ...)."""

    def __init__(self, *, addr_width: int = 21, data_width: int = 32, id_width: int = 12) -> None:
        self.addr_width, self.data_width, self.id_width = addr_width, data_width, id_width
        members = {}
        for ch in ("aw", "ar"):
            members.update({
                f"{ch}id": Out(id_width), f"{ch}addr": Out(addr_width), f"{ch}len": Out(4),
                f"{ch}size": Out(3), f"{ch}burst": Out(2), f"{ch}lock": Out(2), f"{ch}cache": Out(4),
                f"{ch}prot": Out(3), f"{ch}valid": Out(1), f"{ch}ready": In(1),
            })
        members.update({
            "wid": Out(id_width), "wdata": Out(data_width), "wstrb": Out(data_width // 8), "wlast": Out(1),
            "wvalid": Out(1), "wready": In(1),
            "bid": In(id_width), "bresp": In(2), "bvalid": In(1), "bready": Out(1),
            "rid": In(id_width), "rdata": In(data_width), "rresp": In(2), "rlast": In(1), "rvalid": In(1),
            "rready": Out(1),
        })
        super().__init__(members)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, AXI3Signature) and (other.addr_width, other.data_width, other.id_width) == (
            self.addr_width, self.data_width, self.id_width)

    def __hash__(self) -> int:
        return hash((AXI3Signature, self.addr_width, self.data_width, self.id_width))


class AXI3ToTxn(wiring.Component):
    """``axi``: AXI3 slave port; ``txn``: bridge master port (byte addresses, word-aligned).

    The AXI side only arbitrates between the address channels and moves beats; the addresses of a burst are
    walked, and the accesses made, by the :class:`~plazer.gateware.bridges.txn.BurstIssuer` the UART bridge
    uses too.
    """

    def __init__(self, *, addr_width: int = 21, id_width: int = 12, slverr: bool = False) -> None:
        self.addr_width = addr_width
        self.id_width = id_width
        self.slverr = slverr
        super().__init__({
            "axi": In(AXI3Signature(addr_width=addr_width, id_width=id_width)),
            "txn": Out(TxnSignature()),
        })

    def elaborate(self, platform: object) -> Module:
        m = Module()
        axi = self.axi
        m.submodules.issuer = issuer = BurstIssuer()
        wiring.connect(m, issuer.txn, wiring.flipped(self.txn))
        burst, wdata, result = issuer.burst, issuer.wdata, issuer.result
        tid = Signal(self.id_width)
        err = Signal()  # any beat of this write answered with an error
        prefer_read = Signal()  # alternate priority so neither direction can starve the other
        resp_code = Mux(err & self.slverr, RESP_SLVERR, RESP_OKAY)

        def take(ch: str, we: int) -> None:
            """Accept the ``aw``/``ar`` channel's address into the issuer (it is idle in IDLE)."""
            m.d.comb += [
                getattr(axi, f"{ch}ready").eq(burst.ready),
                burst.valid.eq(1),
                burst.payload.addr.eq(getattr(axi, f"{ch}addr")),
                burst.payload.we.eq(we),
                burst.payload.beats.eq(getattr(axi, f"{ch}len")),
                burst.payload.size.eq(getattr(axi, f"{ch}size")),
                burst.payload.step.eq(getattr(axi, f"{ch}burst")),
            ]
            m.d.sync += [tid.eq(getattr(axi, f"{ch}id")), err.eq(0), prefer_read.eq(we)]

        m.d.comb += [wdata.payload.data.eq(axi.wdata), wdata.payload.sel.eq(axi.wstrb)]
        with m.FSM():
            with m.State("IDLE"):
                take_w = axi.awvalid & (~axi.arvalid | ~prefer_read)
                with m.If(take_w):
                    take("aw", 1)
                    m.next = "W"
                with m.Elif(axi.arvalid):
                    take("ar", 0)
                    m.next = "R"
            # ---- writes: beats through the issuer, one response at the end of the burst
            with m.State("W"):
                m.d.comb += [axi.wready.eq(wdata.ready), wdata.valid.eq(axi.wvalid), result.ready.eq(1)]
                with m.If(result.valid):
                    m.d.sync += err.eq(err | result.payload.err)
                    with m.If(result.payload.last):
                        m.next = "B"
            with m.State("B"):
                m.d.comb += [axi.bvalid.eq(1), axi.bid.eq(tid), axi.bresp.eq(resp_code)]
                with m.If(axi.bready):
                    m.next = "IDLE"
            # ---- reads: each result is one R beat
            with m.State("R"):
                m.d.comb += [
                    axi.rvalid.eq(result.valid), axi.rid.eq(tid), axi.rdata.eq(result.payload.data),
                    axi.rresp.eq(Mux(result.payload.err & self.slverr, RESP_SLVERR, RESP_OKAY)),
                    axi.rlast.eq(result.payload.last), result.ready.eq(axi.rready),
                ]
                with m.If(result.valid & axi.rready & result.payload.last):
                    m.next = "IDLE"
        return m
