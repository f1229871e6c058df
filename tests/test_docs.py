"""The docs a reader uses: every results table generated from its JSON (ddpg_uav/cli/docs.py), the pages short,
and every link between them working.

A page and its JSON disagree when a generated block differs from what ``make docs`` would write now: the
generator is run in memory over every page and compared. A table outside a generated block is allowed only where
it is a reference table (named below), not a result; the lab notebook (docs/history/) keeps its tables as typed.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest

from ddpg_uav.cli import docs

REPO = Path(__file__).resolve().parent.parent
PAGES = docs.pages(REPO)
README_LIMIT = 10_000  # bytes: README.md <= 10 KB
PAGE_LIMIT = 25_000  # bytes: each docs page <= 25 KB
LINKED = [*PAGES, REPO / "ddpg_uav" / "policies" / "README.md"]  # the pages whose links are checked

# Tables that describe, not measure: (page, header row). Every other table of README.md and docs/*.md must be a
# generated block.
REFERENCE_TABLES = {
    ("README.md", "| path | what |"),
    ("docs/seeds-side-by-side.md", "| path | what |"),  # what a group run writes, not a result
    ("README.md", "| page | what |"),
    ("docs/results.md", "| page | the experiment | today's result |"),
    ("docs/performance.md", "| page | what |"),
    ("docs/history.md", "| notebook page | what it holds | today's page |"),
    ("docs/history.md", "| task | the default of | prefix |"),
    ("docs/configuration.md", "| task | `tuned/<task>.yaml` | why |"),
    ("docs/configuration.md", "| group | options | what |"),
    ("docs/configuration.md", "| old key (alias) | key |"),
    ("docs/paper.md", "| # | where | the paper | what we do, and why |"),
    ("docs/reliability.md", "| fault | what the package does | test |"),
    ("docs/jsbsim-autopilot.md", "| column | meaning | from |"),
    ("docs/jsbsim-autopilot.md", "| property | trim value | note |"),
}


def _name(path: Path) -> str:
    return str(path.relative_to(REPO))


# ---- the pages and their JSON -------------------------------------------------------------------------------


@pytest.mark.parametrize("page", PAGES, ids=_name)
def test_every_generated_table_is_what_its_json_gives(page: Path) -> None:
    text = page.read_text()
    fresh = docs.rewrite(text, REPO)
    stale = [name for name in docs.block_names(text) if _block(text, name) != _block(fresh, name)]
    assert fresh == text, f"{_name(page)}: blocks {stale} differ from their JSON: run make docs"


def _block(page: str, name: str) -> str:
    start = page.index(f"<!-- table:{name} ")
    return page[start : page.index(f"<!-- /table:{name} -->", start)]


def test_every_table_of_the_generator_is_on_a_page() -> None:
    used = {name for page in PAGES for name in docs.block_names(page.read_text())}
    assert set(docs.TABLES) - used == set()


def test_every_block_names_the_json_it_is_made_from() -> None:
    for page in PAGES:
        text = page.read_text()
        for name in docs.block_names(text):
            start, _ = docs.markers(name, docs.TABLES[name].sources)
            assert start in text, f"{_name(page)}: the block {name} does not name {docs.TABLES[name].sources}"
            assert all((REPO / s).is_file() for s in docs.TABLES[name].sources)
            assert all(s.startswith(("results/", "bench/")) for s in docs.TABLES[name].sources)


def _tables_outside_blocks(text: str) -> list[str]:
    """The header row of every markdown table of ``text`` outside a generated block (table: or seeds:)."""
    headers, inside, previous = [], False, ""
    for line in text.splitlines():
        if re.match(r"<!-- (table|seeds):", line):
            inside = True
        elif re.match(r"<!-- /(table|seeds):", line):
            inside = False
        elif line.startswith("|") and not previous.startswith("|") and not inside:
            headers.append(line.strip())
        previous = line
    return headers


@pytest.mark.parametrize("page", [p for p in PAGES if "history" not in p.relative_to(REPO).parts[1:2]], ids=_name)
def test_every_results_table_is_generated(page: Path) -> None:
    loose = [h for h in _tables_outside_blocks(page.read_text()) if (_name(page), h) not in REFERENCE_TABLES]
    assert loose == [], f"{_name(page)}: tables typed by hand (make them a generated block, or move them to history)"


def test_a_hand_typed_table_is_found() -> None:
    text = "intro\n\n| a | b |\n|---|---|\n| 1 | 2 |\n\n<!-- table:x -->\n| c |\n|---|\n<!-- /table:x -->\n"
    assert _tables_outside_blocks(text) == ["| a | b |"]


# ---- sizes ----------------------------------------------------------------------------------------------------


def test_the_readme_is_short() -> None:
    assert len((REPO / "README.md").read_bytes()) <= README_LIMIT


@pytest.mark.parametrize("page", [p for p in PAGES if p.name != "README.md"], ids=_name)
def test_no_docs_page_is_long(page: Path) -> None:
    assert len(page.read_bytes()) <= PAGE_LIMIT, f"{_name(page)}: split it (one page per experiment)"


# ---- links ----------------------------------------------------------------------------------------------------

LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")
FENCE = re.compile(r"^```.*?^```", re.S | re.M)


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation but '-' and '_' dropped, spaces to '-'."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def anchors(page: Path) -> set[str]:
    """Every heading anchor of a markdown page, repeats numbered as GitHub numbers them."""
    seen: dict[str, int] = {}
    found = set()
    for line in FENCE.sub("", page.read_text()).splitlines():
        if match := re.match(r"#{1,6} (.*)", line):
            base = slug(match[1])
            found.add(base if base not in seen else f"{base}-{seen[base]}")
            seen[base] = seen.get(base, 0) + 1
    return found


INLINE = re.compile(r"`[^`\n]*`")


def links(page: Path) -> list[str]:
    """The relative link targets of a page, outside code blocks and code spans."""
    text = INLINE.sub("", FENCE.sub("", page.read_text()))
    return [t for t in LINK.findall(text) if not re.match(r"[a-z]+:", t)]


@pytest.mark.parametrize("page", LINKED, ids=_name)
def test_every_relative_link_resolves(page: Path) -> None:
    broken = []
    for target in links(page):
        path, _, anchor = target.partition("#")
        resolved = (page.parent / path).resolve() if path else page
        if not resolved.exists():
            broken.append(f"{target} (no file {resolved.relative_to(REPO) if REPO in resolved.parents else resolved})")
        elif anchor and resolved.suffix == ".md" and anchor not in anchors(resolved):
            broken.append(f"{target} (no heading #{anchor})")
    assert broken == [], f"{_name(page)}: {broken}"


def test_the_anchor_rule_is_githubs() -> None:
    assert slug("A pull on the actor's preactivation (`agent.preactivation_l2`)") == (
        "a-pull-on-the-actors-preactivation-agentpreactivation_l2"
    )
    assert slug("`make train` with no arguments") == "make-train-with-no-arguments"
    assert slug("On JSBSim's F-16") == "on-jsbsims-f-16"


def test_a_broken_link_is_found(tmp_path: Path) -> None:
    (tmp_path / "b.md").write_text("# Title\n")
    page = tmp_path / "a.md"
    page.write_text("[ok](b.md#title) [bad](b.md#nope) [gone](c.md) `[x](y)` [web](https://x.org)\n")
    assert links(page) == ["b.md#title", "b.md#nope", "c.md"]
    assert anchors(tmp_path / "b.md") == {"title"}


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


def test_make_docs_check_finds_a_stale_page_and_make_docs_mends_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for name in ("results", "bench", "docs"):
        shutil.copytree(REPO / name, tmp_path / name, ignore=shutil.ignore_patterns("runs"))
    shutil.copy(REPO / "README.md", tmp_path / "README.md")
    assert docs.main(["--check", "--root", str(tmp_path)]) == 0
    page = tmp_path / "docs" / "robustness.md"
    page.write_text(page.read_text().replace("100.0% / 1.004x", "100.0% / 1.001x", 1))
    assert docs.main(["--check", "--root", str(tmp_path)]) == 1
    assert "docs/robustness.md: a generated table differs from its JSON" in capsys.readouterr().err
    assert docs.main(["--root", str(tmp_path)]) == 0
    assert page.read_text() == (REPO / "docs" / "robustness.md").read_text()
