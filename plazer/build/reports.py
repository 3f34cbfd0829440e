"""Reading the numbers a build reports: nextpnr's JSON report (``--report``)."""

from __future__ import annotations

import json


def nextpnr_summary(path: str) -> dict:
    """fmax of the pipeline clock and the cell counts that matter for PLazeR.

    The pipeline clock is the constrained clock with the highest target (nextpnr names it after whatever net
    it merged the PLL output into; the 25 MHz oscillator is the other one).  ``luts`` counts LUT4s
    (``TRELLIS_COMB``), ``dsp`` 18x18 multipliers, ``bram`` 18 kbit block RAMs.
    """
    with open(path) as f:
        rep = json.load(f)
    fmax = rep.get("fmax", {})
    if not fmax:
        raise ValueError(f"{path}: no clock in the timing report")
    key = max(fmax, key=lambda k: fmax[k].get("constraint", 0))
    util = rep.get("utilization", {})

    def used(cell: str) -> int:
        return int(util.get(cell, {}).get("used", 0))

    achieved = float(fmax[key]["achieved"])
    target = float(fmax[key]["constraint"])
    return {
        "clock_net": key,
        "fmax_mhz": round(achieved, 2),
        "target_mhz": round(target, 2),
        "timing_met": achieved >= target,
        "luts": used("TRELLIS_COMB"),
        "ffs": used("TRELLIS_FF"),
        "dsp": used("MULT18X18D"),
        "bram": used("DP16KD"),
        "utilization": {k: v for k, v in util.items() if v.get("used")},
    }
