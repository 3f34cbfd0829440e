"""``plazer bench``: the reference model against the plain OpenCV pipeline, timed in one run."""

from __future__ import annotations

import argparse
import json

from .. import benchmarks, outputs
from ..errors import InputFileError
from . import options


def _update(target: outputs.OutputFile, result: dict) -> None:
    """Rewrite the file's model section through a copy, so the file is never seen half-written."""
    path = target.target
    try:
        old = path.read_text(encoding="utf-8") if path.exists() else None
    except (OSError, UnicodeDecodeError) as e:
        raise InputFileError(f"--write {path}: cannot read it ({e})") from None
    with target:
        if old is not None:
            target.path.write_text(old, encoding="utf-8")
        else:
            target.path.unlink()
        benchmarks.update_section(target.path, benchmarks.SECTION, benchmarks.markdown(result))
        target.commit()


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "bench",
        help="time the bit-exact model against the OpenCV pipeline on 640x480 frames",
        description=benchmarks.__doc__.split("\n\n")[0],
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--reps", type=options.integer(1, 1_000_000), default=30,
                   help="repetitions over the frame set (default 30)")
    p.add_argument("--write", metavar="FILE", help="also update FILE's model section (docs/benchmarks.md)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    target = outputs.OutputFile(args.write, "--write") if args.write else None  # checked before the timing runs
    result = benchmarks.run_bench(reps=args.reps)
    if target is not None:
        _update(target, result)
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
