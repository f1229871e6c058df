"""Where a whole run's time goes, ours against SB3's: the picture of docs/performance.md's "Where a run's time goes".

``python -m ddpg_uav.bench.time_figure --out docs/where_the_time_goes.png FILE.json ...`` reads the
``equal_defaults`` rows (each program at its default threads) of bench JSONs written by ``make bench``'s equal part
(``python -m ddpg_uav.bench --only equal``), and draws one horizontal bar per program and width: ours split into
the loop's phases (``train_loop_time_s``, medians of the runs) with the rest of the median wall time as the
process's start and end, SB3's as one piece, and on each of our bars the speed target of that row as a tick
(``TARGETS``: the speed issue's ours / SB3 ratios).
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NamedTuple

# The speed issue's targets, ours / SB3 at each program's default threads: (hidden key, precision) -> ratio.
TARGETS: dict[tuple[str, str], float] = {
    ("[64,64]", "float32"): 0.33,
    ("[256,256]", "float32"): 0.55,
    ("[256,256]", "bfloat16"): 0.40,
}
# Our bars' pieces, in drawing order: (metrics key or "start", legend text).
PIECES: tuple[tuple[str, str], ...] = (
    ("start", "process start and end, the rest"),
    ("updates", "updates"),
    ("env_step", "env steps"),
    ("acting", "acting"),
    ("buffer_write", "buffer writes"),
    ("periodic", "periodic work"),
)


class Bar(NamedTuple):
    label: str
    pieces: dict[str, float]  # seconds per piece (ours), or {"sb3": wall}
    target_s: float | None  # where the speed target puts this bar's end


def bars_of(bench: dict[str, Any], source: str) -> list[Bar]:
    """The bars of one bench JSON's ``equal_defaults`` rows, SB3 after ours for each width."""
    part = bench.get("equal_defaults")
    if not isinstance(part, dict) or not part.get("by_hidden"):
        raise ValueError(f"{source}: no equal_defaults rows (written by python -m ddpg_uav.bench --only equal)")
    bars = []
    for hidden, row in part["by_hidden"].items():
        sb3 = float(row["sb3_wall_s"]["median"])
        for name, precision in (("ours", "float32"), ("ours_bfloat16", "bfloat16")):
            if f"{name}_wall_s" not in row:
                continue
            loop = row.get(f"{name}_loop_time_s")
            if loop is None:
                raise ValueError(f"{source}: {hidden} {name} has no loop times (a bench run before train_loop_time_s)")
            wall = float(row[f"{name}_wall_s"]["median"])
            phases = {key: float(loop[key]) for key, _ in PIECES[1:]}
            pieces = {"start": max(wall - sum(phases.values()), 0.0), **phases}
            target = TARGETS.get((hidden, precision))
            label = f"ours {hidden}" + (" bfloat16" if precision == "bfloat16" else "")
            bars.append(Bar(label, pieces, None if target is None else target * sb3))
        bars.append(Bar(f"SB3 {hidden}", {"sb3": sb3}, None))
    return bars


def draw(bars: Sequence[Bar], out: Path, title: str) -> None:
    from matplotlib import pyplot as plt

    colors = dict(zip([k for k, _ in PIECES], ["0.7", "tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple"]))
    fig, ax = plt.subplots(figsize=(10, 0.55 * len(bars) + 1.6))
    ys = list(range(len(bars)))[::-1]
    drawn: set[str] = set()
    for y, bar in zip(ys, bars):
        left = 0.0
        for key, seconds in bar.pieces.items():
            name = "SB3 2.9.2, whole run" if key == "sb3" else dict(PIECES)[key]
            color = "0.35" if key == "sb3" else colors[key]
            ax.barh(y, seconds, left=left, color=color, label=None if name in drawn else name, height=0.6)
            drawn.add(name)
            left += seconds
        ax.text(left, y, f" {left:.1f} s", va="center", fontsize=8)
        if bar.target_s is not None:
            label = None if "target" in drawn else "target"
            ax.plot([bar.target_s] * 2, [y - 0.42, y + 0.42], color="black", lw=2, label=label)
            drawn.add("target")
    ax.set_yticks(ys, [b.label for b in bars])
    ax.set_xlabel("wall seconds of the whole process (median of the interleaved runs)")
    ax.set_title(title, fontsize=10)
    ax.grid(True, axis="x", alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    fig.savefig(out, dpi=110, bbox_inches="tight")
    plt.close(fig)


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m ddpg_uav.bench.time_figure", description=__doc__.split("\n")[0])
    parser.add_argument("files", nargs="+", type=Path, help="bench JSON files with equal_defaults rows")
    parser.add_argument("--out", type=Path, default=Path("where_the_time_goes.png"))
    args = parser.parse_args(argv)
    bars: list[Bar] = []
    steps = set()
    for path in args.files:
        try:
            bench = json.loads(path.read_text())
        except (OSError, ValueError) as err:
            parser.error(f"cannot read {path}: {err}")
        try:
            bars += bars_of(bench, str(path))
        except ValueError as err:
            parser.error(str(err))
        steps.add(bench["equal_defaults"].get("steps"))
    title = (
        f"{'/'.join(str(s) for s in sorted(steps, key=str))} transitions at the bench's equal settings, each program "
        "at its default threads\nticks: the speed targets (ours / SB3 at that width)"
    )
    draw(bars, args.out, title)
    print(f"wrote {args.out} ({len(bars)} bars)")


if __name__ == "__main__":
    main()
