"""Estimate every register-to-register path of a synthesised ECP5 netlist, to find all the deep ones at once.

nextpnr reports one critical path per clock, so fixing timing one place-and-route at a time (minutes each)
finds one structure per build.  This reads the netlist yosys wrote (``synth_ecp5``'s JSON: the
``plazer_ulx3s.json`` of a board build, or a synthesis run's) and gives each flip-flop, block-RAM and multiplier
input an arrival time from a fixed delay model: the ECP5 speed-6 logic delays of each cell plus a routing delay
per net that grows with the net's fanout.  Placement is unknown, so the numbers are estimates, not timing: on
the whole SoC the model named 488 endpoints over 6.67 ns where nextpnr's post-route slack histogram put some
340-540 below zero, with the same structures on top.  Use it to list candidates, and place-and-route to
measure.

``python -m plazer.build.depth build/plazer_ulx3s.json --period-ns 6.67`` prints the structures (endpoints
grouped by name, a register's bits together) over the period, worst first, each with the tail of its path.
"""

from __future__ import annotations

import argparse
import collections
import json
import math
import re
import sys
from dataclasses import dataclass
from pathlib import Path

from plazer.errors import ConfigError

__all__ = ["Endpoint", "estimate", "structures", "main"]

#: Routing delay of a net between two slices: a base plus this much per doubling of its fanout (ns).
ROUTE_NS, ROUTE_PER_FANOUT_DOUBLING_NS = 0.55, 0.12
#: Input-to-output delays of the combinational cells (ns), ECP5 speed 6.
LOGIC_NS = {"LUT4": 0.24, "PFUMX": 0.17, "L6MUX21": 0.2}
CARRY_NS, CARRY_SUM_NS, CARRY_INPUT_NS = 0.06, 0.3, 0.45  # CCU2C: CIN->COUT, CIN->S, A..D->S/COUT
#: Clock-to-output of the cells that start paths (ns): a flip-flop; a block RAM without and with its
#: output register; a multiplier; a LUT RAM's read.
START_NS = {"TRELLIS_FF": 0.52, "DP16KD": 5.6, "DP16KD_OUTREG": 1.0, "MULT18X18D": 3.0, "TRELLIS_DPR16X4": 1.2}
#: Setup of a flip-flop's data input, and of its clock enable or set/reset input (ns).
SETUP_NS, SETUP_CTRL_NS = 0.1, 0.3
_SEQUENTIAL = {"TRELLIS_FF", "DP16KD", "MULT18X18D", "ALU54B", "EHXPLLL", "TRELLIS_IO", "BB", "DCCA",
               "TRELLIS_DPR16X4", "OSCG"}
_ENDPOINTS = {"TRELLIS_FF", "DP16KD", "MULT18X18D"}
_CLOCKS = {"CLK", "CLKA", "CLKB", "CLK0", "CLK1", "CLK2", "CLK3"}
# a mux's inputs from the LUTs of its own slice arrive without a route
_LOCAL_INPUTS = {"PFUMX": {"ALUT", "BLUT"}, "L6MUX21": {"D0", "D1"}}


@dataclass(frozen=True)
class Endpoint:
    """One estimated path: its arrival at ``cell``'s ``port`` (ns, setup included) and the nets it ran through."""

    arrival_ns: float
    cell: str
    port: str
    path: tuple[str, ...]


class _Netlist:
    def __init__(self, top: dict) -> None:
        self.cells = top["cells"]
        self.names: dict[int, str] = {}
        for name, net in top["netnames"].items():
            for bit in net["bits"]:
                if isinstance(bit, int) and (bit not in self.names or len(name) < len(self.names[bit])):
                    self.names[bit] = name
        self.driver: dict[int, tuple[str, str]] = {}
        self.fanout: collections.Counter = collections.Counter()
        for cname, cell in self.cells.items():
            for port, bits in cell["connections"].items():
                output = cell["port_directions"].get(port) == "output"
                for bit in bits:
                    if isinstance(bit, int):
                        if output:
                            self.driver[bit] = (cname, port)
                        else:
                            self.fanout[bit] += 1
        self.arrival: dict[int, float] = {}
        self.pred: dict[int, int | None] = {}

    def route(self, bit: int) -> float:
        return ROUTE_NS + ROUTE_PER_FANOUT_DOUBLING_NS * math.log2(max(1, self.fanout[bit]))

    def _inputs(self, cell: dict, out_port: str) -> list[tuple[int, float]]:
        """(input bit, delay from it to ``out_port`` including its route) for a combinational cell."""
        kind = cell["type"]
        out = []
        for port, bits in cell["connections"].items():
            if cell["port_directions"].get(port) != "input":
                continue
            for bit in bits:
                if not isinstance(bit, int):
                    continue
                if kind == "CCU2C":
                    if port == "CIN":
                        out.append((bit, CARRY_NS if out_port == "COUT" else CARRY_SUM_NS))
                    else:
                        out.append((bit, self.route(bit) + CARRY_INPUT_NS))
                elif port in _LOCAL_INPUTS.get(kind, ()):
                    out.append((bit, LOGIC_NS[kind]))
                else:
                    out.append((bit, self.route(bit) + LOGIC_NS.get(kind, 0.3)))
        return out

    def _start(self, cell: dict, port: str) -> float:
        kind = cell["type"]
        if kind == "DP16KD":
            mode = cell["parameters"].get("REGMODE_A" if port.startswith("DOA") else "REGMODE_B", "NOREG")
            return START_NS["DP16KD_OUTREG"] if "OUTREG" in str(mode) else START_NS["DP16KD"]
        return START_NS.get(kind, 0.0)

    def net_arrival(self, bit: int) -> float:
        """Latest arrival at ``bit``, by an explicit-stack depth-first walk (paths run thousands of cells deep
        through carry chains, too deep for recursion)."""
        stack = [bit]
        while stack:
            b = stack[-1]
            if b in self.arrival:
                stack.pop()
                continue
            drv = self.driver.get(b)
            if drv is None or self.cells[drv[0]]["type"] in _SEQUENTIAL:
                self.arrival[b] = 0.0 if drv is None else self._start(self.cells[drv[0]], drv[1])
                self.pred[b] = None
                stack.pop()
                continue
            inputs = self._inputs(self.cells[drv[0]], drv[1])
            todo = [i for i, _ in inputs if i not in self.arrival]
            if todo:
                stack.extend(todo)
                if len(stack) > 4 * len(self.driver) + 16:
                    raise ConfigError("combinational loop in the netlist")
                continue
            best, via = 0.0, None
            for i, delay in inputs:
                if self.arrival[i] + delay > best:
                    best, via = self.arrival[i] + delay, i
            self.arrival[b], self.pred[b] = best, via
            stack.pop()
        return self.arrival[bit]

    def path(self, bit: int) -> tuple[str, ...]:
        out = []
        b: int | None = bit
        while b is not None:
            out.append(self.names.get(b, str(b)))
            b = self.pred.get(b)
        return tuple(reversed(out))


def estimate(netlist: Path | str | dict) -> list[Endpoint]:
    """Every endpoint of the netlist's top module with its estimated arrival, latest first."""
    data = netlist if isinstance(netlist, dict) else json.loads(Path(netlist).read_text())
    tops = [m for m in data.get("modules", {}).values() if m.get("attributes", {}).get("top")]
    if len(tops) != 1:
        raise ConfigError("not a synthesised netlist with one top module (yosys write_json after synth_ecp5)")
    nl = _Netlist(tops[0])
    ends = []
    for cname, cell in nl.cells.items():
        if cell["type"] not in _ENDPOINTS:
            continue
        for port, bits in cell["connections"].items():
            if cell["port_directions"].get(port) != "input" or port in _CLOCKS:
                continue
            setup = SETUP_CTRL_NS if port in ("CE", "LSR") else SETUP_NS
            for bit in bits:
                if isinstance(bit, int) and nl.driver.get(bit) is not None:
                    arrival = nl.net_arrival(bit) + nl.route(bit) + setup
                    ends.append(Endpoint(round(arrival, 3), cname, port, nl.path(bit)))
    ends.sort(key=lambda e: -e.arrival_ns)
    return ends


def _structure(cell: str) -> str:
    """A register's name without the flip-flop and bit suffixes yosys adds, so its bits group together."""
    name = re.sub(r"_TRELLIS_FF_Q.*$", "", cell)
    return re.sub(r"(\[\d+\]|_\d+)$", "", name)


def structures(ends: list[Endpoint], period_ns: float) -> list[tuple[str, int, Endpoint]]:
    """``(structure, endpoints over the period, its worst endpoint)``, worst first."""
    groups: dict[tuple[str, str], list[Endpoint]] = {}
    for e in ends:
        if e.arrival_ns > period_ns:
            groups.setdefault((_structure(e.cell), e.port), []).append(e)
    out = [(f"{name}.{port}", len(lst), lst[0]) for (name, port), lst in groups.items()]
    out.sort(key=lambda g: -g[2].arrival_ns)
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m plazer.build.depth", description=__doc__.split("\n")[0])
    p.add_argument("netlist", type=Path, help="yosys JSON after synth_ecp5 (a board build's plazer_ulx3s.json)")
    p.add_argument("--period-ns", type=float, default=1000 / 150, help="clock period to compare with (default "
                   "150 MHz)")
    p.add_argument("--top", type=int, default=40, help="structures to print (default 40)")
    p.add_argument("--json", action="store_true", help="one JSON object: counts and the structures")
    args = p.parse_args(argv)
    try:
        if not args.netlist.is_file():
            raise ConfigError(f"{args.netlist}: no such file")
        try:
            data = json.loads(args.netlist.read_text())
        except ValueError as e:
            raise ConfigError(f"{args.netlist}: not JSON ({e})") from e
        ends = estimate(data)
    except ConfigError as e:
        print(f"plazer: error: {e}", file=sys.stderr)
        return 2
    groups = structures(ends, args.period_ns)
    over = sum(n for _, n, _ in groups)
    if args.json:
        print(json.dumps({"period_ns": args.period_ns, "endpoints": len(ends), "over": over,
                          "structures": [{"name": name, "endpoints": n, "arrival_ns": e.arrival_ns,
                                          "path": list(e.path[-8:])} for name, n, e in groups[:args.top]]}))
        return 0
    print(f"{over} of {len(ends)} endpoints estimated over {args.period_ns:.2f} ns, in {len(groups)} structures")
    for name, n, e in groups[:args.top]:
        print(f"{e.arrival_ns:6.2f} ns  x{n:<4d} {name}")
        print("           " + " -> ".join(part[-48:] for part in e.path[-6:]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
