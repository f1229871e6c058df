"""Results across seeds of a sweep: ``python -m ddpg_uav.cli.aggregate outputs/multirun/position/<time>``.

Writes ``<dir>/aggregate/`` (``summary.csv``, ``summary.md``, ``jobs.csv``, ``learning_curves.png``) and prints the
summary; what is read and how it is summarised: :mod:`ddpg_uav.evaluation.across_seeds`.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Optional

from ddpg_uav.errors import AggregateError
from ddpg_uav.evaluation.across_seeds import CURVE_TAG, OUT_SUBDIR, SUCCESS_THRESHOLD, aggregate


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m ddpg_uav.cli.aggregate", description=__doc__.split("\n\n")[0])
    parser.add_argument("sweep_dir", type=Path, help="a multirun dir: outputs/multirun/<task>/<time>")
    parser.add_argument("--out", type=Path, default=None, help="where to write (default: <sweep_dir>/aggregate)")
    parser.add_argument("--tag", default=CURVE_TAG, help=f"TensorBoard scalar of the curves (default {CURVE_TAG})")
    parser.add_argument(
        "--threshold",
        type=float,
        default=SUCCESS_THRESHOLD,
        help="success rate whose first crossing is timed (default 0.95)",
    )
    args = parser.parse_args(argv)
    try:
        result = aggregate(args.sweep_dir, args.out, args.tag, args.threshold)
    except AggregateError as err:
        print(f"ddpg-uav-aggregate: {err}", file=sys.stderr)
        return 2
    print((args.out or args.sweep_dir / OUT_SUBDIR).joinpath("summary.md").read_text(), end="")
    print("wrote: " + ", ".join(str(p) for p in result["paths"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
