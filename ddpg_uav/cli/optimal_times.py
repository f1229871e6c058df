"""The endpoint task's optimum over its starts: ``python -m ddpg_uav.cli.optimal_times [--starts N] [--seed S]
[--follower | --potentials]``.

Prints one JSON object: by default the optimal times over ``--starts`` starts drawn as ``UAVEndpoint-v0`` draws
them (:func:`~ddpg_uav.reference.optimum.endpoint_start_statistics`); with ``--follower`` the optimum's own path
flown in the env from as many starts, the check of the time metric
(:func:`~ddpg_uav.reference.optimum.dubins_follower`); with ``--potentials`` each shaping potential's
correlation with minus the time to go on ``--starts`` poses
(:func:`~ddpg_uav.reference.optimum.potential_correlations`).
"""

from __future__ import annotations

import argparse
import json

from ddpg_uav.reference.optimum import dubins_follower, endpoint_start_statistics, potential_correlations

PROG = "python -m ddpg_uav.cli.optimal_times"


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=PROG, description=main.__doc__)
    parser.add_argument("--starts", type=int, default=100_000)
    parser.add_argument("--seed", type=int, default=0)
    what = parser.add_mutually_exclusive_group()
    what.add_argument("--follower", action="store_true", help="fly the optimal Dubins paths in the env")
    what.add_argument("--potentials", action="store_true", help="each shaping potential against the optimum")
    return parser


def main(argv: list[str] | None = None) -> int:
    """``python -m ddpg_uav.cli.optimal_times [--starts N] [--seed S] [--follower | --potentials]``: the
    endpoint task's optimal times over its starts, or (``--follower``) the optimum's own path flown from
    ``--starts`` starts (the check of the metric), or (``--potentials``) each shaping potential's correlation with
    minus the time to go on ``--starts`` poses."""
    parser = _parser()
    args = parser.parse_args(argv)
    if args.starts < 1:
        parser.error("--starts must be >= 1")
    if args.follower:
        print(json.dumps(dubins_follower(args.starts, args.seed), indent=2))
    elif args.potentials:
        print(json.dumps(potential_correlations(args.starts, args.seed), indent=2))
    else:
        print(json.dumps(endpoint_start_statistics(args.starts, args.seed), indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
