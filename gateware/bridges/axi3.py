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

from .txn import TxnSignature

__all__ = ["AXI3Signature", "AXI3ToTxn", "BURST_FIXED", "BURST_INCR", "BURST_WRAP"]

BURST_FIXED, BURST_INCR, BURST_WRAP = 0, 1, 2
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
    """``axi``: AXI3 slave port; ``txn``: bridge master port (byte addresses, word-aligned)."""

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
        axi, req, resp = self.axi, self.txn.req, self.txn.resp
        tid = Signal(self.id_width)
        taddr = Signal(self.addr_width)
        tlen = Signal(4)
        tsize = Signal(3)
        tburst = Signal(2)
        beat = Signal(4)
        wdata = Signal(32)
        wstrb = Signal(4)
        rdata = Signal(32)
        err = Signal()  # this beat (reads) / any beat (writes) answered with an error
        prefer_read = Signal()  # alternate priority so neither direction can starve the other

        # next address of a burst: FIXED stays, INCR steps by the transfer size, WRAP wraps at len*size
        step = Signal(8)
        m.d.comb += step.eq(1 << tsize)
        incr = Signal(self.addr_width)
        m.d.comb += incr.eq(taddr + step)
        wrap_mask = Signal(self.addr_width)
        m.d.comb += wrap_mask.eq(((tlen + 1) << tsize) - 1)
        next_addr = Signal(self.addr_width)
        with m.Switch(tburst):
            with m.Case(BURST_FIXED):
                m.d.comb += next_addr.eq(taddr)
            with m.Case(BURST_WRAP):
                m.d.comb += next_addr.eq((taddr & ~wrap_mask) | (incr & wrap_mask))
            with m.Default():
                m.d.comb += next_addr.eq(incr)
        resp_code = Mux(err & self.slverr, RESP_SLVERR, RESP_OKAY)

        with m.FSM():
            with m.State("IDLE"):
                take_w = axi.awvalid & (~axi.arvalid | ~prefer_read)
                take_r = axi.arvalid & ~take_w
                with m.If(take_w):
                    m.d.comb += axi.awready.eq(1)
                    m.d.sync += [
                        tid.eq(axi.awid), taddr.eq(axi.awaddr), tlen.eq(axi.awlen), tsize.eq(axi.awsize),
                        tburst.eq(axi.awburst), beat.eq(0), err.eq(0), prefer_read.eq(1),
                    ]
                    m.next = "W_DATA"
                with m.Elif(take_r):
                    m.d.comb += axi.arready.eq(1)
                    m.d.sync += [
                        tid.eq(axi.arid), taddr.eq(axi.araddr), tlen.eq(axi.arlen), tsize.eq(axi.arsize),
                        tburst.eq(axi.arburst), beat.eq(0), prefer_read.eq(0),
                    ]
                    m.next = "R_REQ"
            # ---- writes: one beat at a time, one response at the end of the burst
            with m.State("W_DATA"):
                m.d.comb += axi.wready.eq(1)
                with m.If(axi.wvalid):
                    m.d.sync += [wdata.eq(axi.wdata), wstrb.eq(axi.wstrb)]
                    m.next = "W_REQ"
            with m.State("W_REQ"):
                m.d.comb += [
                    req.valid.eq(1), req.payload.addr.eq(taddr & ~3), req.payload.we.eq(1),
                    req.payload.data.eq(wdata), req.payload.sel.eq(wstrb),
                ]
                with m.If(req.ready):
                    m.next = "W_RESP"
            with m.State("W_RESP"):
                m.d.comb += resp.ready.eq(1)
                with m.If(resp.valid):
                    m.d.sync += [err.eq(err | resp.payload.err), beat.eq(beat + 1), taddr.eq(next_addr)]
                    with m.If(beat == tlen):
                        m.next = "B"
                    with m.Else():
                        m.next = "W_DATA"
            with m.State("B"):
                m.d.comb += [axi.bvalid.eq(1), axi.bid.eq(tid), axi.bresp.eq(resp_code)]
                with m.If(axi.bready):
                    m.next = "IDLE"
            # ---- reads: one bus access per beat
            with m.State("R_REQ"):
                m.d.comb += [req.valid.eq(1), req.payload.addr.eq(taddr & ~3), req.payload.we.eq(0),
                             req.payload.sel.eq(0xF)]
                with m.If(req.ready):
                    m.next = "R_RESP"
            with m.State("R_RESP"):
                m.d.comb += resp.ready.eq(1)
                with m.If(resp.valid):
                    m.d.sync += [rdata.eq(resp.payload.data), err.eq(resp.payload.err)]
                    m.next = "R_DATA"
            with m.State("R_DATA"):
                m.d.comb += [
                    axi.rvalid.eq(1), axi.rid.eq(tid), axi.rdata.eq(rdata), axi.rresp.eq(resp_code),
                    axi.rlast.eq(beat == tlen),
                ]
                with m.If(axi.rready):
                    m.d.sync += [beat.eq(beat + 1), taddr.eq(next_addr)]
                    with m.If(beat == tlen):
                        m.next = "IDLE"
                    with m.Else():
                        m.next = "R_REQ"
        return m
