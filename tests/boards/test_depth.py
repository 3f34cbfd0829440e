"""The netlist path estimate: its delay model on a hand-made netlist, the grouping, and bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from plazer.build import depth


def cell(kind: str, **ports: tuple[str, list[int]]) -> dict:
    return {"type": kind, "parameters": {}, "port_directions": {p: d for p, (d, _) in ports.items()},
            "connections": {p: bits for p, (_, bits) in ports.items()}}


def netlist(width: int) -> dict:
    """``width`` flip-flops q[i] -> LUT -> LUT -> flip-flops d[i]; q[0] also drives a carry chain's input."""
    cells = {}
    for i in range(width):
        q, a, b = 10 + 4 * i, 11 + 4 * i, 12 + 4 * i
        cells[f"src_TRELLIS_FF_Q_{i}"] = cell("TRELLIS_FF", CLK=("input", [2]), DI=("input", [3]),
                                              Q=("output", [q]))
        cells[f"l1_{i}"] = cell("LUT4", A=("input", [q]), Z=("output", [a]))
        cells[f"l2_{i}"] = cell("LUT4", A=("input", [a]), B=("input", ["0"]), Z=("output", [b]))
        cells[f"dst_TRELLIS_FF_Q_{i}"] = cell("TRELLIS_FF", CLK=("input", [2]), DI=("input", [b]),
                                              Q=("output", [200 + i]))
    names = {f"q{i}": {"bits": [10 + 4 * i]} for i in range(width)}
    return {"modules": {"top": {"attributes": {"top": 1}, "cells": cells, "netnames": names}}}


def test_two_luts_between_flip_flops() -> None:
    ends = depth.estimate(netlist(3))
    route = depth.ROUTE_NS  # every net here has one sink
    expect = depth.START_NS["TRELLIS_FF"] + 2 * (route + depth.LOGIC_NS["LUT4"]) + route + depth.SETUP_NS
    dst = [e for e in ends if e.cell.startswith("dst")]
    assert len(dst) == 3 and all(e.arrival_ns == pytest.approx(expect, abs=1e-3) for e in dst)
    assert dst[0].path[0] == "q0"  # the path starts at the source flip-flop's net
    (name, n, worst), = depth.structures(ends, period_ns=expect - 0.01)
    assert (name, n) == ("dst.DI", 3) and worst in dst  # a register's bits are one structure
    assert depth.structures(ends, period_ns=expect + 0.01) == []


def test_cli_prints_and_refuses_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    good = tmp_path / "n.json"
    good.write_text(json.dumps(netlist(2)))
    assert depth.main([str(good), "--period-ns", "1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["over"] == 2 and out["structures"][0]["name"] == "dst.DI"
    for bad, message in [(tmp_path / "missing.json", "no such file"), (tmp_path / "x.json", "not JSON"),
                         (tmp_path / "empty.json", "one top module")]:
        if bad.name == "x.json":
            bad.write_text("{")
        elif bad.name == "empty.json":
            bad.write_text("{}")
        assert depth.main([str(bad)]) == 2
        assert message in capsys.readouterr().err
