"""``plazer bench``: the reference model against the plain OpenCV pipeline, timed in one run."""

from __future__ import annotations

import argparse
import json

from .. import benchmarks


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "bench",
        help="time the bit-exact model against the OpenCV pipeline on 640x480 frames",
        description=benchmarks.__doc__.split("\n\n")[0],
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--reps", type=int, default=30, help="repetitions over the frame set (default 30)")
    p.add_argument("--write", metavar="FILE", help="also update FILE's model section (docs/benchmarks.md)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.reps < 1:
        from ..errors import ConfigError

        raise ConfigError(f"--reps must be >= 1, got {args.reps}")
    result = benchmarks.run_bench(reps=args.reps)
    if args.write:
        benchmarks.update_section(args.write, benchmarks.SECTION, benchmarks.markdown(result))
    if args.json:
        print(json.dumps(result))
    else:
        print(f"model (bit-exact, all segments)   {result['model_ms']:8.3f} ms/frame  {result['ratio']:.2f}x OpenCV")
        print(
            f"model (bit-exact, strongest)      {result['model_strongest_ms']:8.3f} ms/frame  "
            f"{result['ratio_strongest']:.2f}x OpenCV"
        )
        print(f"OpenCV pipeline (not exact)       {result['opencv_ms']:8.3f} ms/frame")
        print(f"model bit-exact with the spec: {result['bit_exact']}")
    return 0 if result["bit_exact"] else 1
