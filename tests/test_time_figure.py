"""The where-the-time-goes figure (ddpg_uav.bench.time_figure): which bars it reads from a bench JSON, how our
bars split, where the targets sit, and the one-line refusals."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from ddpg_uav.bench import time_figure
from ddpg_uav.bench.time_figure import TARGETS, bars_of

PUBLISHED = [
    Path(__file__).resolve().parent.parent / "bench" / "amd-epyc-zen5" / name
    for name in ("equal64_20k_phases.json", "equal256_20k_phases.json")
]


def _row(wall: float, sb3: float, bfloat16: bool = False) -> dict[str, Any]:
    loop = {"acting": 1.0, "env_step": 2.0, "buffer_write": 0.5, "updates": 10.0, "periodic": 0.5, "updates_count": 9}
    row: dict[str, Any] = {
        "ours_wall_s": {"median": wall},
        "sb3_wall_s": {"median": sb3},
        "ours_loop_time_s": loop,
    }
    if bfloat16:
        row.update({"ours_bfloat16_wall_s": {"median": wall - 2}, "ours_bfloat16_loop_time_s": dict(loop, updates=8.0)})
    return row


def test_our_bars_split_the_median_wall_into_the_loop_phases_and_the_rest() -> None:
    bench = {
        "equal_defaults": {"steps": 100, "by_hidden": {"[64,64]": _row(20.0, 50.0), "[256,256]": _row(60, 100, True)}}
    }
    bars = bars_of(bench, "x.json")
    assert [b.label for b in bars] == [
        "ours [64,64]",
        "SB3 [64,64]",
        "ours [256,256]",
        "ours [256,256] bfloat16",
        "SB3 [256,256]",
    ]
    ours = bars[0]
    assert ours.pieces == {
        "start": 6.0,
        "updates": 10.0,
        "env_step": 2.0,
        "acting": 1.0,
        "buffer_write": 0.5,
        "periodic": 0.5,
    }
    assert sum(ours.pieces.values()) == 20.0
    assert ours.target_s == pytest.approx(TARGETS[("[64,64]", "float32")] * 50.0)
    assert bars[1].pieces == {"sb3": 50.0} and bars[1].target_s is None
    assert sum(bars[3].pieces.values()) == 58.0 and bars[3].pieces["updates"] == 8.0
    assert bars[3].target_s == pytest.approx(0.40 * 100.0)


@pytest.mark.parametrize(
    ("bench", "message"),
    [
        ({"equal": {}}, "x.json: no equal_defaults rows"),
        (
            {"equal_defaults": {"by_hidden": {"[64,64]": {"ours_wall_s": {"median": 1}, "sb3_wall_s": {"median": 2}}}}},
            "x.json: [64,64] ours has no loop times",
        ),
    ],
)
def test_a_file_without_the_rows_is_refused_naming_it(bench: dict[str, Any], message: str) -> None:
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]")):
        bars_of(bench, "x.json")


def test_the_published_figure_files_draw(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "time.png"
    time_figure.main(["--out", str(out), *map(str, PUBLISHED)])
    assert out.stat().st_size > 10_000
    assert capsys.readouterr().out.strip() == f"wrote {out} (5 bars)"


def test_the_command_refuses_an_unreadable_file_in_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"equal": {}}))
    with pytest.raises(SystemExit) as exit_info:
        time_figure.main(["--out", str(tmp_path / "t.png"), str(bad)])
    assert exit_info.value.code == 2
    assert f"{bad}: no equal_defaults rows" in capsys.readouterr().err.strip().splitlines()[-1]
