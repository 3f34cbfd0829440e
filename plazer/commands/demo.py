"""``plazer demo``: the built-in scene through a backend to ranges, pictures and an error report.

Renders :func:`plazer.scene.render_demo` (fixed geometry, seeded noise), runs the frame through the chosen
backend (default: the best available one; gateware backends register themselves in :mod:`plazer.backends`),
triangulates the positions and compares them with the scene's exact truth.  The frame is also run with the
other segment mode, so the report shows what strongest-segment does in the columns a reflection falls in.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from .. import backends, calibrate, outputs, pictures, ranging, scene, spec
from ..camera import DEMO_CAMERA, DEMO_LASER
from ..errors import ConfigError

# What the issue asks of the demo (model backend, noise on): checked with --check and by tests/test_demo.py.
ACCEPT_MEDIAN = 0.001
ACCEPT_P95 = 0.005
ACCEPT_RETURNED = 0.95
BINARY_MIN_WEIGHT = 2  # binary weights count pixels: 32 lit pixels in one column would never happen


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "demo",
        help="render the demo scene, detect, range, and write pictures and ranges",
        description=__doc__.split("\n\n")[1].replace("\n", " "),
    )
    p.add_argument("--out", type=Path, default=Path("out/demo"), metavar="DIR",
                   help="output folder (default out/demo)")
    p.add_argument("--backend", default=None, metavar="NAME",
                   help=f"pipeline backend (default: best available; known: {', '.join(backends.names())})")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the summary")
    p.add_argument("--seed", type=int, default=0, help="noise/speckle seed of the render (default 0)")
    p.add_argument("--sigma", type=float, default=spec.DEFAULT_SIGMA,
                   help=f"Gaussian sigma, px (default {spec.DEFAULT_SIGMA})")
    p.add_argument("--taps", type=int, default=spec.DEFAULT_TAPS, help=f"kernel taps (default {spec.DEFAULT_TAPS})")
    p.add_argument("--threshold", type=int, default=scene.DEMO_THRESHOLD,
                   help=f"weight threshold, DN (default {scene.DEMO_THRESHOLD}: above the demo's ambient)")
    p.add_argument("--min-weight", type=int, default=None,
                   help=f"minimum column weight for a return (default {spec.DEFAULT_MIN_WEIGHT}; with --binary "
                        f"{BINARY_MIN_WEIGHT}, since a binary weight is a pixel count)")
    p.add_argument("--segment", choices=("strongest", "all"), default="strongest",
                   help="which lit pixels count per column (default strongest)")
    p.add_argument("--binary", action="store_true", help="the original binary weight (I >= threshold)")
    p.add_argument("--no-compare", action="store_true",
                   help="skip the second run with the other segment mode (no reflection report)")
    p.add_argument("--check", action="store_true",
                   help="exit 1 unless the issue's accuracy targets are met (median, p95, returned fraction)")
    calibrate.add_calibration_argument(p)
    p.set_defaults(func=run)


def _clean(x: object) -> object:
    """JSON has no NaN/inf: they become null."""
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def run(args: argparse.Namespace) -> int:
    t_start = time.perf_counter()
    if args.seed < 0:
        raise ConfigError(f"--seed must be >= 0, got {args.seed}")
    segment = spec.SegmentMode.STRONGEST if args.segment == "strongest" else spec.SegmentMode.ALL
    weight = spec.WeightMode.BINARY if args.binary else spec.WeightMode.SUBPIXEL
    min_weight = args.min_weight
    if min_weight is None:
        min_weight = BINARY_MIN_WEIGHT if args.binary else spec.DEFAULT_MIN_WEIGHT
    config = scene.demo_config(sigma=args.sigma, taps=args.taps, threshold=args.threshold,
                               min_weight=min_weight, segment_mode=segment, weight_mode=weight)
    backend = backends.get(args.backend)
    camera, laser = calibrate.camera_and_laser(args, DEMO_CAMERA, DEMO_LASER)
    steps = 4 if args.no_compare else 5
    bar = tqdm(total=steps, desc="demo", file=sys.stderr, disable=None, leave=False)

    bar.set_postfix_str("render")
    t = time.perf_counter()
    rendered = scene.render_demo(seed=args.seed)
    render_s = time.perf_counter() - t
    bar.update()

    bar.set_postfix_str(f"backend {backend.name}")
    t = time.perf_counter()
    result = backend.run(rendered.frame, config)
    backend_s = time.perf_counter() - t
    bar.update()

    tri = ranging.Triangulator(camera, laser)
    scan = tri.scan(result.positions)
    truth = rendered.truth
    # A device elaborated for more taps runs the kernel zero-padded (Config.padded), so its dark border band is
    # that of its own tap count: the truth columns that band hides are excluded, like the kernel's own band.
    border_taps = max(config.taps, int(result.stats.get("taps", config.taps)))
    report = ranging.evaluate(scan, truth, taps=border_taps, height=camera.height)

    refl: dict = {}
    if not args.no_compare:
        bar.set_postfix_str("other segment mode")
        other_mode = spec.SegmentMode.ALL if segment is spec.SegmentMode.STRONGEST else spec.SegmentMode.STRONGEST
        other = tri.scan(backend.run(rendered.frame, config.__class__(**{**config.__dict__,
                                                                         "segment_mode": other_mode})).positions)
        pair = (scan, other) if segment is spec.SegmentMode.ALL else (other, scan)
        refl = ranging.reflection_bias(pair[0], pair[1], truth, taps=border_taps)
        bar.update()

    bar.set_postfix_str("write")
    out: Path = args.out
    label = f"plazer demo: backend {backend.name}, seed {args.seed}"
    pictures.save_png(out / "overlay.png", pictures.overlay(
        rendered.frame, scan.rows, truth.row, truth.reflection_row, taps=border_taps, label=label))
    summary_lines = [
        f"returned {report['columns_returned_true_surface']}/{report['columns_true_surface']} true-surface columns",
        f"range error median {_pct(report['range_rel_err_median'])}, p95 {_pct(report['range_rel_err_p95'])}",
    ]
    hfov = math.degrees(2 * math.atan2(camera.width / 2, camera.fx))
    pictures.save_png(out / "scan.png", pictures.scan_plot(scan, truth.point, hfov_deg=hfov,
                                                           laser_origin=laser.origin, lines=summary_lines))
    outputs.write_csv(out / "ranges.csv", scan, extra={
        "true_row_px": truth.row, "true_range_camera_m": truth.range_camera, "reflection_row_px": truth.reflection_row})
    n_points = outputs.write_ply(out / "points.ply", scan)
    bar.update()

    wall_s = time.perf_counter() - t_start
    summary: dict = {
        "backend": backend.name,
        **report,
        **refl,
        "wall_s": wall_s,
        "render_s": render_s,
        "backend_s": backend_s,
        "seed": args.seed,
        "border_taps": border_taps,
        "config": {"sigma": args.sigma, "taps": config.taps, "kernel": list(config.kernel),
                   "threshold": config.threshold, "min_weight": config.min_weight,
                   "segment_mode": config.segment_mode.name.lower(), "weight_mode": config.weight_mode.name.lower()},
        "calibration": str(args.calibration) if args.calibration else None,
        "points_written": n_points,
        "out": str(out),
        "backend_stats": dict(result.stats),
    }
    for k, v in result.stats.items():  # e.g. bit_exact, cycles: also at top level where they do not collide
        summary.setdefault(k, v)
    accept = {
        "range_rel_err_median": report["range_rel_err_median"] <= ACCEPT_MEDIAN,
        "range_rel_err_p95": report["range_rel_err_p95"] <= ACCEPT_P95,
        "returned_fraction": report["returned_fraction"] >= ACCEPT_RETURNED,
    }
    summary["accept"] = accept
    summary = _clean(summary)
    outputs.write_json(out / "ranges.json", scan, meta={"summary": summary})
    bar.close()

    if args.json:
        print(json.dumps(summary))
    else:
        _print_summary(summary, report, refl)
    if args.check and not all(accept.values()):
        return 1
    return 0


def _pct(x: float | None) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{x * 100:.3f} %"


def _print_summary(s: dict, report: dict, refl: dict) -> None:
    ok = "ok" if all(s["accept"].values()) else "NOT MET"
    print(f"plazer demo  backend={s['backend']}  seed={s['seed']}  "
          f"config: sigma {s['config']['sigma']} taps {s['config']['taps']} threshold {s['config']['threshold']} "
          f"min_weight {s['config']['min_weight']} {s['config']['segment_mode']}")
    print(f"  columns {s['columns']}: {report['columns_true_surface']} with a true surface "
          f"(+{report['columns_excluded_border']} in the border band), {s['columns_with_return']} returned, "
          f"{report['false_returns']} false returns")
    print(f"  returned {report['returned_fraction'] * 100:.1f} % of true-surface columns")
    print(f"  range error vs truth: median {_pct(report['range_rel_err_median'])}  "
          f"p95 {_pct(report['range_rel_err_p95'])}  (targets 0.1 % / 0.5 % / 95 %: {ok})")
    print(f"  row error: median {report['row_err_median_px']:.3f} px  p95 {report['row_err_p95_px']:.3f} px")
    if refl:
        print(f"  reflection ({refl['reflection_columns']} columns): p95 range error "
              f"{_pct(refl['reflection_range_rel_err_all_p95'])} all segments -> "
              f"{_pct(refl['reflection_range_rel_err_strongest_p95'])} strongest segment; columns off by > 0.25 px "
              f"{refl['reflection_columns_pulled_all']} -> {refl['reflection_columns_pulled_strongest']}")
    stats = s.get("backend_stats") or {}
    if stats:
        print("  backend: " + ", ".join(f"{k}={v}" for k, v in stats.items()))
    print(f"  time: render {s['render_s']:.2f} s, backend {s['backend_s']:.3f} s, total {s['wall_s']:.2f} s")
    print(f"  wrote {s['out']}/overlay.png scan.png ranges.csv ranges.json points.ply ({s['points_written']} points)")
