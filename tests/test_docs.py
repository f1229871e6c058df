"""make docs: every results table of the docs generated from its JSON (ddpg_uav/cli/docs.py).

The generator's pieces on small inputs, and the two tables that make reproduce and make robustness write
themselves (results/summary.md, results/robustness.md) written again from their JSON.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ddpg_uav.cli import docs

REPO = Path(__file__).resolve().parent.parent

# ---- the generator's pieces -----------------------------------------------------------------------------------


def test_numbers_are_written_as_the_tables_write_them() -> None:
    assert (docs.num(1.00424), docs.num(None), docs.num(float("nan")), docs.num(3.0, ".0f")) == ("1.004", "-", "-", "3")
    assert (docs.percent(0.995), docs.percent(None)) == ("99.5%", "-")
    assert [docs.sci(v) for v in (0.26, 0.00035, 9.4e-7, 0, None)] == ["0.26", "3.5e-4", "9.4e-7", "0", "-"]
    assert docs.sci(2.51e-4, 1) == "3e-4"
    assert [docs.kilo(v) for v in (15000, 27500, 105932, None)] == ["15", "27.5", "105.9", "-"]
    assert docs.spread({"median": 2.0, "min": 1.0, "max": 3.0}, ".1f", " s") == "2.0 s [1.0-3.0]"
    assert docs.table(["a", "b"], [["1", "2"]], "lr") == "| a | b |\n|---|---:|\n| 1 | 2 |\n"


def test_per_seed_cells() -> None:
    assert docs.joined(["1.000", "1.000"]) == "1.000 each"
    assert docs.joined(["1.000", "0.990"], "0.995") == "1.000 / 0.990 (mean 0.995)"
    assert docs.joined(["1.000"], "1.000") == "1.000"
    assert docs.joined(["-", "-"]) == "- / -"


def test_a_runs_command_gives_its_overrides_seed_and_task() -> None:
    run = {"command": 'make train TASK=endpoint ARGS="seed=3 agent.n_steps=3 train.torch_threads=1" (a note)'}
    assert docs.overrides_of(run["command"]) == ["agent.n_steps=3", "train.torch_threads=1"]
    assert (docs.seed_of(run), docs.task_of(run), docs.label_of(run)) == (3, "endpoint", "agent.n_steps=3")
    assert docs.seed_of({"command": "make train TASK=position"}) == 0
    assert docs.seed_of({"command": "python -m x", "test_seed": 1000004}) == 4
    assert docs.seed_of({"command": "python -m x"}) is None
    assert docs.is_command(docs.label_of({"command": "python -m ddpg_uav.reproduce"}))
    assert docs.common_words(["a=1 b=2", "b=2 c=3"]) == ["b=2"]


RUNS = [
    {
        "command": 'make train TASK=position ARGS="seed=1 x=1"',
        "stopped_at_transitions": 20000,
        "test_success_best_pt": 1.0,
        "time_ratio_mean": 1.02,
        "command_rate_mean_per_s": 0.25,
        "sign_flip_fraction": 0.01,
    },
    {
        "command": 'make train TASK=position ARGS="seed=0 x=1"',
        "stopped_at_transitions": 15000,
        "test_success_best_pt": 1.0,
        "time_ratio_mean": 1.00,
        "command_rate_mean_per_s": 12.5,
        "sign_flip_fraction": 0.4,
    },
    {"command": 'make train TASK=position ARGS="seed=0 x=1 y=2"', "stopped_by_hand_at_transitions": 67000},
    {
        "command": 'make train TASK=position ARGS="seed=1 x=1 y=2"',
        "trained_transitions": 60000,
        "best_pt_at_transitions": 35000,
        "test_success_best_pt": 0.998,
        "time_ratio_mean": 1.03,
    },
]


def test_runs_are_grouped_by_what_they_changed_and_ordered_by_seed() -> None:
    groups = docs.group_runs(RUNS)
    assert [(label, [docs.seed_of(r) for r in runs]) for label, runs in groups] == [
        ("x=1", [0, 1]),
        ("x=1 y=2", [0, 1]),
    ]
    _, second = groups[1]
    assert [docs.stop_cell(r) for r in second] == ["stopped by hand at 67", "35"]
    assert docs.stops_cell(second) == "stopped by hand at 67 / 35 (of 60)"
    assert docs.TIME.cell(second) == "- / 1.030"
    assert docs.SUCCESS.cell(groups[0][1]) == "1.000 each"
    assert docs.TIME.cell(groups[0][1]) == "1.000 / 1.020 (mean 1.010)"
    assert docs.COMMAND.cell(groups[0][1]) == "12.5 / 0.250"


def test_a_runs_table_names_its_command_and_what_every_row_shares() -> None:
    text = docs.runs_table(RUNS)
    assert text.startswith('*Each row: `make train TASK=position ARGS="seed=N x=1 <row>"`')
    assert "| (nothing more) | 0 / 1 | 15 / 20 | 1.000 each |" in text
    assert "| `y=2` | 0 / 1 | stopped by hand at 67 / 35 (of 60) | - / 0.998 |" in text


def test_the_rolling_crossing_reads_either_spelling() -> None:
    assert docs.rolling(docs.crossing({"rolling_success_95_at": [95000, 214.4]})) == "95k 214 s"
    assert docs.rolling(docs.crossing({"rolling_success_95_at_transitions": 117000.0})) == "117k"
    assert docs.rolling(docs.crossing({})) == "-"
    assert [docs.yes_no(v) for v in (True, False, None)] == ["yes", "no", "-"]


def test_the_reproduction_table_is_make_reproduces_own() -> None:
    """results/summary.md (written by make reproduce) holds the same rows the generator writes from the JSON."""
    assert docs.render("reproduction", REPO) in (REPO / "results" / "summary.md").read_text()


def test_the_robustness_table_is_make_robustness_own() -> None:
    table = docs.render("robustness", REPO).split("\n\n", 1)[1]
    assert table in (REPO / "results" / "robustness.md").read_text()


def test_the_seeds_headline_is_the_seed_reports_summary(tmp_path: Path) -> None:
    report = {
        "task": "position",
        "command": "make seeds TASK=position N=2",
        "summary": {
            "seeds": 2,
            "learned": 1,
            "learned_ci95": [0.09, 0.91],
            "wall_s_median": 60.4,
            "wall_s_max": 99.6,
            "time_ratio_median": 1.0091,
            "time_ratio_worst": 1.023,
            "command_rate_median": 0.251,
        },
    }
    row = docs.seeds_headline({"x.json": report}).splitlines()[2]
    cells = "| position | **1 of 2** | 0.09-0.91 | 60 s / 100 s | 1.009x / 1.023x | 0.25 |"
    assert row == f"{cells} `make seeds TASK=position N=2` |"


def test_the_equal_settings_tables_read_the_bench_files() -> None:
    payload = {
        "equal": {
            "repeats": 3,
            "by_hidden": {
                "[64,64]": {
                    "ours_wall_s": {"median": 20.0, "min": 19.0, "max": 21.0},
                    "sb3_wall_s": {"median": 40.0, "min": 39.0, "max": 41.0},
                    "ratio_ours_over_sb3": {"median": 0.5, "min": 0.48, "max": 0.52},
                }
            },
        }
    }
    rows = (docs.EqualRow("[64,64]", "f.json", "equal", "[64,64]"),)
    line = docs.equal_table({"f.json": payload}, rows).splitlines()[2]
    assert line == "| [64,64] | 20.0 s [19.0-21.0] | 40.0 s [39.0-41.0] | **0.50** [0.48-0.52] | 3 |"


# ---- the pages rewritten ----------------------------------------------------------------------------------------

TINY = {"tiny": docs.Table(("results/x.json",), lambda data: f"value {data['results/x.json']['v']}\n")}


def test_a_block_is_rewritten_from_its_json_with_its_markers(tmp_path: Path) -> None:
    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "x.json").write_text(json.dumps({"v": 7}))
    page = "before\n<!-- table:tiny (old) -->\nvalue 6\n<!-- /table:tiny -->\nafter\n"
    fresh = docs.rewrite(page, tmp_path, TINY)
    start, end = docs.markers("tiny", ("results/x.json",))
    assert fresh == f"before\n{start}\nvalue 7\n{end}\nafter\n"
    assert docs.rewrite(fresh, tmp_path, TINY) == fresh
    with pytest.raises(ValueError, match="no generated table named 'other'"):
        docs.rewrite("<!-- table:other -->\n<!-- /table:other -->\n", tmp_path, TINY)
    with pytest.raises(ValueError, match="never closed"):
        docs.rewrite("<!-- table:tiny -->\n", tmp_path, TINY)
