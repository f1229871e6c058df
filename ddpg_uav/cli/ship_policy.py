"""Ship a policy: ``python -m ddpg_uav.cli.ship_policy CHECKPOINT OUT "COMMAND THAT TRAINED IT"`` writes the
policy part of a training checkpoint (:func:`ddpg_uav.policies.export_policy`) as a file that
:func:`~ddpg_uav.policies.load_policy` reads, with the command recorded inside it (ddpg_uav/policies/README.md)."""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import Optional

from ddpg_uav.policies import export_policy


def main(argv: Optional[Sequence[str]] = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) != 3:
        print("usage: python -m ddpg_uav.cli.ship_policy CHECKPOINT OUT 'command that trained it'", file=sys.stderr)
        return 2
    print(f"wrote {export_policy(*args)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
