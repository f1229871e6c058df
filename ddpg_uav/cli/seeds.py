"""How often the default of a task learns, measured on seeds nobody tuned on: ``make seeds TASK=<task> N=20``.

``make seeds`` trains the task's default (``make train TASK=<task>`` with nothing else) on ``N`` fresh seeds,
``FIRST``, ``FIRST + 1``, ... (1000 by default, never used by any tuning), two at a time as a sweep
(:mod:`ddpg_uav.cli.sweep`: a rerun skips the finished ones), then this module reads each run's test report of
``checkpoints/best.pt`` (``<run>/eval/metrics.json``) and writes the across-seed figures:

- the **learning success rate**: the fraction of seeds whose best.pt reaches at least ``--threshold`` (0.99)
  test success, with its 95% Wilson interval (a count of seeds, not of episodes);
- wall time of each seed's job, from its start to its last test report (training, validation and the final
  tests: ``job_status.json``'s ``ended - started``; a job that was resumed counts its training time,
  ``train_wall_time_s``, instead), median and max;
- the mean time over the optimum of each seed's successful test flights, median and worst across seeds;
- the command activity (mean abs(dN_a/dt) [1/s]), median and worst;
- per seed: test success, time ratio, command rate, wall time, transitions trained, whether the run reached its
  stop score (``reached_stop_score``) and the best validation score it saw.

A seed whose run failed or never finished counts as a seed that did not learn, and is named. Output:
``<out>/<task>.json`` (the numbers), ``<out>/<task>.md`` (the table docs/seeds.md quotes) and ``<out>/<task>.png``
(per seed: the transitions it trained, by attempt, and its flights' time over the optimum).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Optional

import numpy as np

from ddpg_uav.evaluation.across_seeds import job_seed
from ddpg_uav.evaluation.episodes import wilson_interval
from ddpg_uav.training.layout import read_status

FINAL_METRICS = Path("eval") / "metrics.json"
THRESHOLD = 0.99


def seed_record(run_dir: Path) -> dict[str, Any]:
    """One seed's row: its best.pt test figures, or ``status`` saying why there are none."""
    overrides = run_dir / ".hydra" / "overrides.yaml"
    seed = job_seed(run_dir, None if overrides.is_file() else [])
    record: dict[str, Any] = {"seed": seed, "run_dir": str(run_dir)}
    try:
        metrics = json.loads((run_dir / FINAL_METRICS).read_text())
    except (OSError, ValueError):
        return {**record, "status": "unfinished"}
    keys = ("success_rate", "time_ratio_mean", "command_rate_mean", "train_wall_time_s", "train_steps")
    record.update({key: metrics.get(key) for key in keys})
    status = read_status(run_dir) or {}
    job_wall = None
    if status.get("status") == "completed" and not status.get("resumed") and "ended" in status:
        job_wall = float(status["ended"]) - float(status["started"])
    record.update(
        wall_s=job_wall if job_wall is not None else metrics.get("train_wall_time_s"),
        status="ok",
        reached_stop_score=metrics.get("reached_stop_score"),
        best_validation_score=metrics.get("best_validation_score"),
        attempts=metrics.get("restarts", 0) + 1,
    )
    return record


def learned(record: dict[str, Any], threshold: float = THRESHOLD) -> bool:
    """Whether a seed's best.pt reached ``threshold`` test success (a run that never finished did not)."""
    return record["status"] == "ok" and (record.get("success_rate") or 0.0) >= threshold


def _median_max(values: Sequence[Optional[float]]) -> tuple[Optional[float], Optional[float]]:
    finite = [float(v) for v in values if v is not None and np.isfinite(v)]
    if not finite:
        return None, None
    return float(np.median(finite)), float(np.max(finite))


def summarize_seeds(records: Sequence[dict[str, Any]], threshold: float = THRESHOLD) -> dict[str, Any]:
    """The across-seed figures of :func:`seed_record` rows (module docstring)."""
    wins = sum(learned(r, threshold) for r in records)
    n = len(records)
    lo, hi = wilson_interval(wins, n) if n else (None, None)
    wall = _median_max([r.get("wall_s") for r in records])
    ratio = _median_max([r.get("time_ratio_mean") for r in records])
    rate = _median_max([r.get("command_rate_mean") for r in records])
    return {
        "seeds": n,
        "threshold": threshold,
        "learned": wins,
        "learned_fraction": wins / n if n else None,
        "learned_ci95": [lo, hi],
        "not_learned": [r["seed"] for r in records if not learned(r, threshold)],
        "wall_s_median": wall[0],
        "wall_s_max": wall[1],
        "time_ratio_median": ratio[0],
        "time_ratio_worst": ratio[1],
        "command_rate_median": rate[0],
        "command_rate_worst": rate[1],
    }


def _fmt(value: Any, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def markdown(task: str, summary: dict[str, Any], records: Sequence[dict[str, Any]], command: str) -> str:
    """The table of one task's seeds, headline first."""
    s = summary
    lo, hi = s["learned_ci95"]
    lines = [
        f"**{task}**: {s['learned']} of {s['seeds']} fresh seeds learn (best.pt >= {s['threshold']:.0%} test "
        f"success; 95% Wilson interval {_fmt(lo, '.2f')}-{_fmt(hi, '.2f')}); wall median "
        f"{_fmt(s['wall_s_median'], '.0f')} s, max {_fmt(s['wall_s_max'], '.0f')} s; time over the optimum "
        f"median {_fmt(s['time_ratio_median'], '.3f')}x, worst {_fmt(s['time_ratio_worst'], '.3f')}x; command "
        f"activity median {_fmt(s['command_rate_median'], '.2f')}/s, worst {_fmt(s['command_rate_worst'], '.2f')}/s.",
        "",
        f"Command: `{command}`",
        "",
        "| seed | test success | time / optimum | command [1/s] | wall [s] | transitions | attempts | stop score |",
        "|---:|---:|---:|---:|---:|---:|---:|:---|",
    ]
    for r in sorted(records, key=lambda r: (r["seed"] is None, r["seed"])):
        if r["status"] != "ok":
            lines.append(f"| {r['seed']} | {r['status']} | | | | | | |")
            continue
        reached = {True: "reached", False: "not reached", None: "-"}[r.get("reached_stop_score")]
        lines.append(
            f"| {r['seed']} | {_fmt(r['success_rate'], '.3f')} | {_fmt(r['time_ratio_mean'], '.3f')} | "
            f"{_fmt(r['command_rate_mean'], '.2f')} | {_fmt(r['wall_s'], '.0f')} | "
            f"{_fmt(r['train_steps'], 'd')} | {r['attempts']} | {reached} |"
        )
    return "\n".join(lines) + "\n"


def block_markers(task: str) -> tuple[str, str]:
    """The comments around a task's generated table in a docs page (``--docs``)."""
    start = f"<!-- seeds:{task} (generated by python -m ddpg_uav.cli.seeds; do not edit) -->"
    return start, f"<!-- /seeds:{task} -->"


def with_table(page: str, task: str, table: str) -> str:
    """``page`` with the block between ``task``'s markers replaced by ``table``; ValueError if it has no block."""
    start, end = block_markers(task)
    if start not in page or end not in page:
        raise ValueError(f"the page has no block {start} ... {end}")
    head, rest = page.split(start, 1)
    _, tail = rest.split(end, 1)
    return f"{head}{start}\n{table}{end}{tail}"


def table_of(results_dir: Path, task: str) -> str:
    """The table of ``<results_dir>/<task>.json``, as :func:`markdown` writes it."""
    payload = json.loads((results_dir / f"{task}.json").read_text())
    return markdown(task, payload["summary"], payload["per_seed"], payload["command"])


def figure(task: str, records: Sequence[dict[str, Any]], threshold: float = THRESHOLD) -> Any:
    """Two panels over the seeds: transitions trained (coloured by the attempts the restart rule needed, hatched
    where best.pt fell short of ``threshold``) and the mean time over the optimum."""
    from ddpg_uav.evaluation.plotting import plt

    rows = sorted((r for r in records if r["status"] == "ok"), key=lambda r: r["seed"])
    labels = [str(r["seed"]) for r in rows]
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    colours = {1: "tab:blue", 2: "tab:orange", 3: "tab:red", 4: "tab:purple"}
    for k, r in enumerate(rows):
        ok = learned(r, threshold)
        top.bar(
            k,
            (r.get("train_steps") or 0) / 1000,
            color=colours.get(r["attempts"], "k"),
            hatch=None if ok else "//",
        )
        bottom.bar(k, r.get("time_ratio_mean") or 0.0, color="tab:green" if ok else "tab:gray")
    from matplotlib.patches import Patch

    handles = [
        Patch(color=colour, label=f"{attempts} attempt{'s' if attempts > 1 else ''}")
        for attempts, colour in colours.items()
        if any(r["attempts"] == attempts for r in rows)
    ]
    top.set_ylabel("transitions trained [k]")
    top.legend(handles=handles, loc="upper right", fontsize=8)
    top.set_title(f"{task}: make train TASK={task} on fresh seeds, one bar a seed")
    ratios = [r.get("time_ratio_mean") or 1.0 for r in rows]
    bottom.set_ylim(1.0, max(1.05, max(ratios, default=1.0) * 1.01))
    bottom.set_ylabel("time / optimum")
    bottom.set_xticks(range(len(rows)), labels, rotation=90, fontsize=8)
    bottom.set_xlabel("seed")
    fig.tight_layout()
    return fig


def find_runs(sweep_dir: Path) -> list[Path]:
    """The job dirs of a sweep (``<sweep>/<k>/``), in job order."""
    jobs = [p for p in sweep_dir.iterdir() if p.is_dir() and p.name.isdigit()]
    return sorted(jobs, key=lambda p: int(p.name))


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m ddpg_uav.cli.seeds", description=__doc__.split("\n\n")[0])
    parser.add_argument("sweep_dir", type=Path, help="the sweep make seeds trained into")
    parser.add_argument("--task", required=True, help="the task's name (names the output files)")
    parser.add_argument("--out", type=Path, default=Path("results") / "seeds", help="where <task>.json/.md go")
    parser.add_argument("--threshold", type=float, default=THRESHOLD, help="test success that counts as learned")
    parser.add_argument("--command", default="", help="the command that trained the seeds (quoted in the table)")
    parser.add_argument("--docs", type=Path, default=None, help="a docs page whose seeds:<task> block gets the table")
    return parser


def main(argv: Optional[Sequence[str]] = None) -> int:
    args = _parser().parse_args(argv)
    if not args.sweep_dir.is_dir():
        print(f"seed_report: {args.sweep_dir} is not a directory (run make seeds first)", file=sys.stderr)
        return 2
    runs = find_runs(args.sweep_dir)
    if not runs:
        print(f"seed_report: {args.sweep_dir} holds no job dirs (0/, 1/, ...)", file=sys.stderr)
        return 2
    records = [seed_record(run) for run in runs]
    summary = summarize_seeds(records, args.threshold)
    command = args.command or f"make seeds TASK={args.task} N={len(records)}"
    args.out.mkdir(parents=True, exist_ok=True)
    payload = {"task": args.task, "command": command, "summary": summary, "per_seed": records}
    (args.out / f"{args.task}.json").write_text(json.dumps(payload, indent=2) + "\n")
    table = markdown(args.task, summary, records, command)
    (args.out / f"{args.task}.md").write_text(table)
    from ddpg_uav.evaluation.plotting import save_figure

    save_figure(figure(args.task, records, args.threshold), args.out / f"{args.task}.png")
    if args.docs is not None:
        try:
            args.docs.write_text(with_table(args.docs.read_text(), args.task, table))
        except (OSError, ValueError) as err:
            print(f"seed_report: cannot update {args.docs}: {err}", file=sys.stderr)
            return 2
    print(table.split("\n", 1)[0])
    print(f"wrote {args.out / f'{args.task}.json'} and {args.out / f'{args.task}.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
