"""Backend "pipeline": a frame through :class:`~plazer.gateware.pipeline.LaserLinePipeline` in Amaranth's
simulator (ROM-fed, see :mod:`plazer.gateware.fullframe`), checked against the model."""

from __future__ import annotations

import time

import numpy as np

from plazer import backends, model

from .fullframe import run_fullframe

__all__ = ["run"]


def run(frame: np.ndarray, config: model.Config) -> backends.BackendResult:
    """Positions from the simulated gateware; the stats say whether they equal :func:`plazer.model.process`."""
    model.check_frame(frame)
    t0 = time.monotonic()
    taps = max(config.taps, 3)
    r = run_fullframe(frame, config, taps, progress=True)
    exact = r["positions"] == model.process(frame, config)
    return backends.BackendResult(
        positions=r["positions"],
        stats={
            "bit_exact": bool(exact),
            "cycles": r["cycles"],
            "pixels": r["pixels"],
            "latency": r["latency"],
            "taps": taps,
            "wall_s": round(time.monotonic() - t0, 2),
        },
    )


backends.register(
    backends.Backend(
        "pipeline",
        "the Amaranth streaming pipeline in Amaranth's simulator (slow: about a minute or more per 640x480 frame)",
        run,
        priority=5,
    )
)
