"""The front door: every command in the code blocks of README.md and docs/*.md, run the way a user types it.

The commands are read out of the docs, so the docs cannot drift from what is tested. They run in a temporary
copy of the repository (its tracked and unignored files) that reuses the suite's ``.venv/`` (no rebuild per
command), with small budgets added through ``ARGS``. The few that cannot run as written follow fixed rules:

- ``make test`` is not run from inside itself (the suite is that command);
- ``make tensorboard`` is started, one page is fetched over HTTP, and it is stopped;
- ``make reproduce`` and ``make bench`` run in their quick forms (``reproduce-quick``, ``bench-quick``), the
  first on one task, configuration and seed, the second on its env part (the rest is timed, not tested);
- a sweep runs at most two jobs (two seeds, or one seed of each swept value when ``ARGS`` sweeps a key);
- a placeholder run dir (``RUN=outputs/<task>/<time>``, ``DIR=outputs/multirun/...``) is replaced by a real
  one made earlier in the module;
- a command that already has ``ARGS`` gets the budget keys appended (Hydra: the later value wins).

Beside them, the promises the README makes about what those commands do: where a run lands, that ``make eval``
evaluates the run just trained (not the shipped policy) with the numbers of the run's own report, and that it
says so when it falls back to a shipped policy.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shlex
import shutil
import signal
import socket
import subprocess
import time
import urllib.request
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import pytest

pytestmark = pytest.mark.slow  # minutes: make test-fast skips this module

# `make test` runs the suite on every core (pytest-xdist, --dist loadgroup: a file's tests stay on one worker,
# see conftest.py). This module is a third of the suite, so the commands that need no run of the module's own
# copy (`make train` ... `make eval` share one) go to a second worker, in a copy of their own.
STANDALONE = pytest.mark.xdist_group("documented_commands_standalone")
STANDALONE_TARGETS = {"sweep", "aggregate", "reproduce", "reproduce-quick", "bench", "bench-quick", "robustness"}

REPO = Path(__file__).resolve().parent.parent
DOC_FILES = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
SHELL_LANGS = {"bash", "sh", "shell", "console"}
RUN_DIR_NAME = re.compile(r"^\d{4}-\d{2}-\d{2}_\d{2}-\d{2}-\d{2}$")

# Budgets: a few hundred transitions, a few dozen test episodes.
TRAIN_BUDGET = [
    "train.total_steps=300",
    "train.learning_starts=100",
    "train.log_every=100",
    "train.eval_every=150",
    "train.eval_episodes=20",
    "train.checkpoint_every=300",
    "train.progress=false",
    "eval.episodes=50",
    "eval.num_envs=50",
]
EVAL_BUDGET = ["eval.episodes=50", "eval.num_envs=50", "eval.figure_episodes=1"]  # one replay / video is checked
JSBSIM_BUDGET = ["eval.episodes=3", "eval.num_envs=3", "eval.jsbsim_envs=3", "eval.figure_episodes=2"]
REPRODUCE_BUDGET = [
    "--tasks",
    "attitude",
    "--configs",
    "best",
    "--seeds",
    "1",
    *(
        f"--override={key}"
        for key in (
            "train.total_steps=300",
            "train.eval_every=300",
            "train.learning_starts=100",
            "eval.episodes=20",
            "eval.num_envs=20",
        )
    ),
]
BENCH_BUDGET = ["--only", "env"]
MAX_JOBS = 2  # a documented sweep runs at most this many jobs here
TIMEOUT_S = 300


# ---- reading the docs ----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class DocBlock:
    source: str  # "README.md:12"
    lang: str
    text: str


def code_blocks(path: Path) -> list[DocBlock]:
    """Every fenced code block of a markdown file, with its language and first line number."""
    blocks, lang, start, lines = [], None, 0, []
    for number, line in enumerate(path.read_text().splitlines(), 1):
        stripped = line.strip()
        if lang is None and stripped.startswith("```"):
            lang, start, lines = stripped[3:].strip().lower(), number, []
        elif lang is not None and stripped.startswith("```"):
            blocks.append(DocBlock(f"{path.relative_to(REPO)}:{start}", lang, "\n".join(lines)))
            lang = None
        elif lang is not None:
            lines.append(line)
    return blocks


def documented_commands() -> list[tuple[str, list[str]]]:
    """(where, argv) for each command line of every shell code block; comments dropped as the shell drops them."""
    commands = []
    for path in DOC_FILES:
        for block in code_blocks(path):
            if block.lang not in SHELL_LANGS:
                continue
            for offset, line in enumerate(block.text.splitlines(), 1):
                argv = shlex.split(line, comments=True)
                if argv:
                    commands.append((f"{block.source}+{offset}", argv))
    return commands


def documented_python() -> list[DocBlock]:
    return [b for path in DOC_FILES for b in code_blocks(path) if b.lang == "python"]


COMMANDS = documented_commands()


# ---- the user's copy of the repository -----------------------------------------------------------------------


def _repo_files() -> list[str]:
    listed = subprocess.run(
        ["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=REPO, capture_output=True, check=True
    ).stdout.decode()
    return [name for name in listed.split("\0") if name and (REPO / name).is_file()]


def _user_env() -> dict[str, str]:
    """The environment of a user's shell: none of the make variables of the `make test` running this suite."""
    env = {k: v for k, v in os.environ.items() if k not in ("MAKEFLAGS", "MFLAGS", "MAKELEVEL", "MAKEOVERRIDES")}
    env.pop("TASK", None)
    env.pop("RUN", None)
    env.pop("ARGS", None)
    return env


def make_copy(dest: Path) -> Path:
    """A copy of the repo as a fresh clone has it, with the suite's .venv/ linked in and up to date for make."""
    venv = REPO / ".venv"
    if not (venv / "bin" / "python").is_file():
        pytest.skip("the documented commands run through make with the repo's .venv/ (make test builds it)")
    for name in _repo_files():
        target = dest / name
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(REPO / name, target)
    # The copy's .venv/ links the suite's interpreter and packages, but holds install stamps of its own, newer
    # than pyproject.toml / constraints.txt and each newer than the one it depends on: make in the copy never
    # runs pip (which would point the shared venv's editable install at this temporary copy).
    (dest / ".venv").mkdir()
    for entry in venv.iterdir():
        if not entry.name.startswith(".installed"):
            (dest / ".venv" / entry.name).symlink_to(entry)
    now = time.time()
    for name in ("pyproject.toml", "constraints.txt"):
        os.utime(dest / name, (now - 100, now - 100))
    # the Makefile defines each stamp after the ones it depends on
    stamps = dict.fromkeys(re.findall(r"\$\(VENV\)/(\.installed[\w-]*)", (REPO / "Makefile").read_text()))
    for i, stamp in enumerate(stamps):
        (dest / ".venv" / stamp).touch()
        os.utime(dest / ".venv" / stamp, (now - 50 + i, now - 50 + i))
    return dest


@dataclass
class Result:
    argv: list[str]
    returncode: int
    stdout: str
    stderr: str

    @property
    def lines(self) -> list[str]:
        """stdout without make's echo of the recipe."""
        return [line for line in self.stdout.splitlines() if not line.startswith(".venv/bin/")]

    def check(self) -> Result:
        assert self.returncode == 0, f"{shlex.join(self.argv)} exited {self.returncode}:\n{self.stderr[-3000:]}"
        return self


@dataclass
class UserRepo:
    root: Path
    runs: dict[str, Path] = field(default_factory=dict)  # task -> the run dir `make train TASK=<task>` made
    sweep_dir: Optional[Path] = None

    def run(self, argv: list[str], timeout: float = TIMEOUT_S) -> Result:
        proc = subprocess.run(argv, cwd=self.root, env=_user_env(), capture_output=True, text=True, timeout=timeout)
        return Result(argv, proc.returncode, proc.stdout, proc.stderr)

    def train(self, argv: list[str]) -> Path:
        """Run a documented `make train`, budget appended; the run dir it printed, checked to be where promised."""
        result = self.run(with_args(argv, TRAIN_BUDGET)).check()
        printed = [line.split(":", 1)[1].strip() for line in result.lines if line.startswith("run dir:")]
        assert printed, result.stdout[-2000:]
        run_dir = Path(printed[-1])
        task = make_vars(argv).get("TASK", "position")
        assert run_dir.parent == self.root / "outputs" / task, f"run dir {run_dir} is not outputs/{task}/<time>/"
        assert RUN_DIR_NAME.match(run_dir.name), run_dir.name
        assert f"make eval RUN={run_dir}" in result.stdout  # the closing lines print a command that works
        self.runs[task] = run_dir
        return run_dir

    def ensure_run(self, task: str) -> Path:
        if task not in self.runs:
            self.train(["make", "train", f"TASK={task}"])
        return self.runs[task]


def make_vars(argv: list[str]) -> dict[str, str]:
    return dict(arg.split("=", 1) for arg in argv[2:] if "=" in arg and not arg.startswith("-"))


def with_args(argv: list[str], budget: list[str]) -> list[str]:
    """The command with ``budget`` appended to its ARGS (added if it has none)."""
    out, found = [], False
    for arg in argv:
        if arg.startswith("ARGS="):
            arg, found = f"{arg} {shlex.join(budget)}", True
        out.append(arg)
    return out if found else [*out, f"ARGS={shlex.join(budget)}"]


def with_var(argv: list[str], name: str, value: str) -> list[str]:
    return [f"{name}={value}" if arg.startswith(f"{name}=") else arg for arg in argv]


def metrics_of(report_dir: Path) -> dict:
    return json.loads((report_dir / "metrics.json").read_text())


def wrote_dir(result: Result) -> Path:
    """The report dir an evaluation printed (``wrote <dir>/metrics.json``)."""
    paths = [Path(line.split(" ", 1)[1]) for line in result.lines if line.startswith("wrote ")]
    assert paths, result.stdout[-2000:]
    return paths[0].parent


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def user_repo(tmp_path_factory: pytest.TempPathFactory) -> UserRepo:
    return UserRepo(make_copy(tmp_path_factory.mktemp("clone")))


# ---- one test per documented command ------------------------------------------------------------------------


def run_train(repo: UserRepo, argv: list[str]) -> None:
    seeds = [
        int(a.split("=", 1)[1])
        for a in shlex.split(make_vars(argv).get("ARGS", ""))
        if a.startswith("train.num_seeds=")
    ]
    if seeds and seeds[-1] > 1:
        run_seeds_side_by_side(repo, argv, seeds[-1])
        return
    run_dir = repo.train(argv)
    best, final = metrics_of(run_dir / "eval"), metrics_of(run_dir / "eval" / "final")
    assert best["policy"] == "best" and best["checkpoint"] == str(run_dir / "checkpoints" / "best.pt")
    assert final["policy"] == "final" and final["checkpoint"] == str(run_dir / "checkpoints" / "latest.pt")
    assert best["seed"] == final["seed"] and best["episodes"] == final["episodes"] == 50


def run_seeds_side_by_side(repo: UserRepo, argv: list[str], seeds: int) -> None:
    """``make train ARGS="train.num_seeds=N"``, on at most two seeds (the suite's time): the parent run dir it
    printed, a complete run dir per member (seeds 0..N-1) and the members' table."""
    seeds = min(seeds, 2)
    args = " ".join(
        f"train.num_seeds={seeds}" if a.startswith("train.num_seeds=") else a
        for a in shlex.split(make_vars(argv)["ARGS"])
    )
    result = repo.run(with_args(with_var(argv, "ARGS", args), TRAIN_BUDGET)).check()
    printed = [line.split(":", 1)[1].strip() for line in result.lines if line.startswith("run dir:")]
    assert printed, result.stdout[-2000:]
    run_dir = Path(printed[-1])
    task = make_vars(argv).get("TASK", "position")
    assert run_dir.parent == repo.root / "outputs" / task and RUN_DIR_NAME.match(run_dir.name), run_dir
    for seed in range(seeds):
        member = run_dir / f"seed_{seed}"
        best = metrics_of(member / "eval")
        assert best["policy"] == "best" and best["checkpoint"] == str(member / "checkpoints" / "best.pt")
    assert (run_dir / "members.md").is_file() and f"| {seeds - 1} |" in (run_dir / "members.md").read_text()
    assert f"make eval RUN={run_dir / 'seed_0'}" in result.stdout


def check_replays(result: Result, args: str) -> None:
    """What eval.acmi / eval.video promise: a Tacview file / an animation per recorded episode, in the report."""
    out = wrote_dir(result)
    if "eval.acmi=true" in args:
        assert sorted(p.name for p in (out / "acmi").iterdir())[:1] == ["episode_0.acmi"], result.stdout[-2000:]
    if "eval.video=true" in args:
        assert sorted(p.name for p in (out / "video").iterdir())[:1] == ["episode_0.gif"], result.stdout[-2000:]


def run_eval(repo: UserRepo, argv: list[str]) -> None:
    variables = make_vars(argv)
    task = variables.get("TASK")
    if "RUN" in variables:
        placeholder = Path(variables["RUN"])
        if not (repo.root / placeholder).exists():  # a documented example path: evaluate a real run instead
            task = task or (placeholder.parts[1] if len(placeholder.parts) > 2 else "position")
            argv = with_var(argv, "RUN", str(repo.ensure_run(task)))
        result = repo.run(with_args(argv, EVAL_BUDGET)).check()
        assert result.lines[0].startswith("evaluating "), result.lines[:2]
        check_replays(result, variables.get("ARGS", ""))
        return
    task = task or "position"
    run_dir = repo.ensure_run(task)
    result = repo.run(with_args(argv, EVAL_BUDGET)).check()
    # the newest run of that task, never the shipped policy; the report lands beside the run's own
    assert result.lines[0] == f"evaluating the newest run of task {task}: {run_dir / 'checkpoints' / 'best.pt'}"
    assert wrote_dir(result).parent == run_dir / "evals"
    report, own = metrics_of(wrote_dir(result)), metrics_of(run_dir / "eval")
    assert (report["checkpoint"], report["success_rate"]) == (own["checkpoint"], own["success_rate"])
    check_replays(result, variables.get("ARGS", ""))


def run_tensorboard(repo: UserRepo, argv: list[str]) -> None:
    repo.ensure_run("position")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    proc = subprocess.Popen(
        [*argv, f"PORT={port}"],
        cwd=repo.root,
        env=_user_env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        # TensorBoard loads event files in the background: ask until the training scalars are there
        deadline, tags = time.monotonic() + 90, {}
        while time.monotonic() < deadline and not any("charts/SPS" in t for t in tags.values()):
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/data/plugin/scalars/tags", timeout=5) as r:
                    tags = json.loads(r.read())
            except OSError:
                pass
            time.sleep(0.5)
        assert any("charts/SPS" in t for t in tags.values()), f"make tensorboard did not serve outputs/: {tags}"
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=30)


def run_sweep(repo: UserRepo, argv: list[str]) -> None:
    variables = make_vars(argv)
    swept = [arg.count(",") + 1 for arg in shlex.split(variables.get("ARGS", "")) if "," in arg]
    values = swept[0] if swept else 1
    task = variables.get("TASK", "position")
    seeds = max(1, min(int(variables.get("SEEDS", 3)), MAX_JOBS // values))
    result = repo.run(with_args(with_var(argv, "SEEDS", str(seeds)), TRAIN_BUDGET)).check()
    sweeps = sorted((repo.root / "outputs" / "multirun" / task).iterdir())
    assert sweeps and RUN_DIR_NAME.match(sweeps[-1].name), sweeps
    repo.sweep_dir = sweeps[-1]
    # each job's seeds in one process (<job>/seed_<k>/), unless one seed or SIDE_BY_SIDE=0
    side_by_side = variables.get("SIDE_BY_SIDE", "1") != "0" and seeds > 1
    runs = repo.sweep_dir.glob("*/seed_*/eval/metrics.json" if side_by_side else "*/eval/metrics.json")
    assert len(list(runs)) == seeds * values, result.stdout[-2000:]
    groups = [p for p in repo.sweep_dir.iterdir() if (p / "seed_group.json").is_file()]
    assert len(groups) == (values if side_by_side else 0)
    assert (repo.sweep_dir / "aggregate" / "summary.md").is_file()


def run_seeds(repo: UserRepo, argv: list[str]) -> None:
    """make seeds on at most two seeds and a tiny budget (ARGS), so its report goes beside the runs, never over
    the published results/seeds/ and docs/seeds.md."""
    variables = make_vars(argv)
    task = variables.get("TASK", "position")
    n = min(int(variables.get("N", 20)), 2)
    argv = with_var(argv, "N", str(n)) if "N" in variables else [*argv, f"N={n}"]
    published = [repo.root / "results" / "seeds" / f"{task}.json", repo.root / "docs" / "seeds.md"]
    before = [p.read_bytes() if p.is_file() else None for p in published]
    result = repo.run(with_args(argv, TRAIN_BUDGET)).check()
    sweep = sorted((repo.root / "outputs" / "seeds" / task).iterdir())[-1]
    report = json.loads((sweep / "report" / f"{task}.json").read_text())
    assert report["summary"]["seeds"] == n and report["per_seed"][0]["seed"] == 1000, result.stdout[-2000:]
    assert f"of {n} fresh seeds learn" in result.stdout
    assert [p.read_bytes() if p.is_file() else None for p in published] == before


def run_aggregate(repo: UserRepo, argv: list[str]) -> None:
    if repo.sweep_dir is None:
        run_sweep(repo, ["make", "sweep", "TASK=attitude", "SEEDS=2"])
    assert repo.sweep_dir is not None
    summary = repo.sweep_dir / "aggregate" / "summary.md"
    summary.unlink()
    repo.run(with_var(argv, "DIR", str(repo.sweep_dir))).check()
    assert "checkpoints/best.pt" in summary.read_text()


def run_reproduce(repo: UserRepo, argv: list[str]) -> None:
    argv = ["make", "reproduce-quick", *argv[2:]]  # the full pipeline takes hours: its quick form, same code
    result = repo.run(with_args(argv, REPRODUCE_BUDGET), timeout=600).check()
    table = (repo.root / "results-quick" / "summary.md").read_text()
    assert "| attitude | DDPG, `experiment=best` | best.pt | 1 |" in table, result.stdout[-2000:]
    # the published results/ are the committed ones, untouched (the checkout's ignored run dirs, results/runs/,
    # which a full `make reproduce` leaves there, are not part of what a clone has)
    published = sorted(name for name in _repo_files() if Path(name).parts[0] == "results")
    in_copy = sorted(str(p.relative_to(repo.root)) for p in (repo.root / "results").rglob("*") if p.is_file())
    assert in_copy == published
    assert [n for n in published if (REPO / n).read_bytes() != (repo.root / n).read_bytes()] == []


def run_robustness(repo: UserRepo, argv: list[str]) -> None:
    out = repo.root / "outputs" / "robustness-test"
    budget = ["--tasks", "attitude", "--winds", "0", "10", "--episodes", "40", "--out", str(out)]
    published = _digest(repo.root / "results" / "robustness.md")
    result = repo.run(with_args(argv, budget)).check()
    assert f"wrote {out / 'robustness.md'}" in result.stdout
    assert "| attitude | shipped |" in (out / "robustness.md").read_text()
    assert _digest(repo.root / "results" / "robustness.md") == published  # the published table stays


def run_jsbsim(repo: UserRepo, argv: list[str]) -> None:
    variables = make_vars(argv)
    task = variables.get("TASK", "position")
    if "RUN" in variables and not (repo.root / variables["RUN"]).exists():  # a placeholder: a real run instead
        argv = with_var(argv, "RUN", str(repo.ensure_run(task)))
    result = repo.run(with_args(argv, JSBSIM_BUDGET)).check()
    report_dir = wrote_dir(result)
    assert report_dir.parent == repo.root / "outputs" / "jsbsim" / task
    report = metrics_of(report_dir)
    assert (report["flight_model"], report["aircraft"], report["episodes"]) == ("jsbsim", "f16", 3)
    assert set(report["point_mass"]) >= {"success_rate", "time_ratio_mean"} and "flight_quality" in report
    assert (report_dir / "flight_models.png").is_file()
    assert any(line.startswith("flight model ") and line.endswith(" JSBSim f16") for line in result.lines)


def run_bench(repo: UserRepo, argv: list[str]) -> None:
    argv = ["make", "bench-quick", *argv[2:]]
    published = {name: _digest(repo.root / "bench" / name) for name in ("results.json", "scaling.png")}
    result = repo.run(with_args(argv, BENCH_BUDGET), timeout=600).check()
    assert "wrote outputs/bench-quick/results.json" in result.stdout
    assert "env" in json.loads((repo.root / "outputs" / "bench-quick" / "results.json").read_text())
    assert published == {name: _digest(repo.root / "bench" / name) for name in published}  # never rewritten


def run_export(repo: UserRepo, argv: list[str]) -> None:
    """The three files, under outputs/export/<task>/<time>/, of the policy the first line names."""
    result = repo.run(argv, timeout=300).check()
    written = [Path(line.split(" ", 1)[1]) for line in result.lines if line.startswith("wrote ")]
    assert sorted(p.name for p in written) == ["policy.json", "policy.onnx", "policy.pt2"], result.stdout[-2000:]
    out = written[0].parent
    spec = json.loads((out / "policy.json").read_text())
    assert out.parent == repo.root / "outputs" / "export" / spec["task"] and RUN_DIR_NAME.match(out.name)
    variables = make_vars(argv)
    assert spec["task"] == variables.get("TASK", spec["task"])
    # after make train: that run's best.pt (what load_policy(<run>) and make eval take), by name and digest
    run_dir = repo.runs.get(spec["task"]) if "RUN" not in variables else Path(variables["RUN"])
    if run_dir is not None:
        best = run_dir / "checkpoints" / "best.pt"
        assert spec["source_checkpoint"] == str(best) and spec["source_sha256"] == _digest(best)
    assert spec["source_checkpoint"] in result.lines[0] or Path(spec["source_checkpoint"]).name in result.lines[0]


def run_help(repo: UserRepo, argv: list[str]) -> None:
    targets = {line.split()[0] for line in repo.run(argv).check().lines if line.strip()}
    assert {"train", "eval", "export", "test", "tensorboard", "sweep", "reproduce", "bench"} <= targets, targets


def run_docs(repo: UserRepo, argv: list[str]) -> None:
    """`make docs` on a clone rewrites nothing: every generated table already is what its JSON gives."""
    pages = [repo.root / "README.md", *sorted((repo.root / "docs").rglob("*.md"))]
    before = {page: _digest(page) for page in pages}
    result = repo.run(argv).check()
    assert "is up to date" in result.stdout, result.stdout[-2000:]
    assert before == {page: _digest(page) for page in pages}


def run_setup(repo: UserRepo, argv: list[str]) -> None:
    repo.run(argv).check()


def not_from_inside_itself(repo: UserRepo, argv: list[str]) -> None:
    """`make test` is the command running this suite; running it here would recurse."""
    assert "test:" in (repo.root / "Makefile").read_text()


MAKE_RULES = {
    "train": run_train,
    "eval": run_eval,
    "export": run_export,
    "tensorboard": run_tensorboard,
    "sweep": run_sweep,
    "seeds": run_seeds,
    "aggregate": run_aggregate,
    "reproduce": run_reproduce,
    "reproduce-quick": run_reproduce,
    "robustness": run_robustness,
    "jsbsim": run_jsbsim,
    "bench": run_bench,
    "bench-quick": run_bench,
    "help": run_help,
    "docs": run_docs,
    "setup": run_setup,
    "test": not_from_inside_itself,
}


def test_the_docs_show_the_two_commands() -> None:
    readme = [argv for where, argv in COMMANDS if where.startswith("README.md")]
    assert ["make", "train", "TASK=position"] in readme and ["make", "test"] in readme


@pytest.mark.parametrize(
    "where,argv",
    [
        pytest.param(where, argv, marks=[STANDALONE] if argv[1:2] and argv[1] in STANDALONE_TARGETS else [])
        for where, argv in COMMANDS
    ],
    ids=[f"{w} {shlex.join(a)}" for w, a in COMMANDS],
)
def test_documented_command(user_repo: UserRepo, where: str, argv: list[str]) -> None:
    assert argv[0] == "make" and len(argv) >= 2, (
        f"{where}: {shlex.join(argv)!r}: no rule to run this documented command in tests/{Path(__file__).name}"
    )
    rule = MAKE_RULES.get(argv[1])
    assert rule is not None, f"{where}: make {argv[1]}: no rule to run this target in tests/{Path(__file__).name}"
    rule(user_repo, argv)


@pytest.mark.parametrize("block", documented_python(), ids=lambda b: b.source)
def test_documented_python(user_repo: UserRepo, block: DocBlock) -> None:
    script = user_repo.root / "snippet.py"
    script.write_text(block.text + "\n")
    result = user_repo.run([str(user_repo.root / ".venv" / "bin" / "python"), str(script)], timeout=120)
    assert result.returncode == 0, f"{block.source}:\n{result.stderr[-3000:]}"


# ---- what the README promises about them ---------------------------------------------------------------------


def test_the_readme_snippet_flies_a_run_of_make_train_as_it_flies_the_shipped_policy(user_repo: UserRepo) -> None:
    """ "load_policy("position")  # shipped policy; or a run dir": the run make train TASK=position trains sees
    the bearing in turn steps too (4 inputs), and flies the default env's eq. (6) observations (3) all the same."""
    run_dir = user_repo.ensure_run("position")
    shipped = 'ddpg_uav.load_policy("position")'
    (block,) = [b for b in documented_python() if shipped in b.text and "UAVPosition-v0" in b.text]
    script = user_repo.root / "snippet_run.py"
    script.write_text(
        block.text.replace(shipped, f"ddpg_uav.load_policy({str(run_dir)!r})")
        + "\nassert policy.obs_dim == 4 and obs.shape[1] == 3, (policy.obs_dim, obs.shape)\n"
    )
    result = user_repo.run([str(user_repo.root / ".venv" / "bin" / "python"), str(script)], timeout=120)
    assert result.returncode == 0, result.stderr[-3000:]


def test_make_eval_after_training_evaluates_that_run_with_its_own_numbers(user_repo: UserRepo) -> None:
    run_dir = user_repo.ensure_run("position")
    own = metrics_of(run_dir / "eval")
    before = {p: _digest(p) for p in sorted((run_dir / "eval").rglob("*")) if p.is_file()}
    for argv in (["make", "eval", "TASK=position"], ["make", "eval", f"RUN={run_dir}"]):
        result = user_repo.run(with_args(argv, EVAL_BUDGET)).check()
        report = metrics_of(wrote_dir(result))
        assert report["checkpoint"] == str(run_dir / "checkpoints" / "best.pt"), shlex.join(argv)
        assert report["policy"] == "best" and not report["shipped"]
        for key in ("episodes", "seed", "success_rate", "mean_return"):
            assert report[key] == own[key], (shlex.join(argv), key)
    # the run's own reports are still there, unchanged
    assert before == {p: _digest(p) for p in sorted((run_dir / "eval").rglob("*")) if p.is_file()}


def test_make_eval_of_a_checkpoint_file_gives_that_policys_numbers(user_repo: UserRepo) -> None:
    run_dir = user_repo.ensure_run("position")
    latest = run_dir / "checkpoints" / "latest.pt"
    result = user_repo.run(with_args(["make", "eval", f"RUN={latest}"], EVAL_BUDGET)).check()
    report, final = metrics_of(wrote_dir(result)), metrics_of(run_dir / "eval" / "final")
    assert report["policy"] == "final" and report["checkpoint"] == str(latest)
    assert (report["success_rate"], report["mean_return"]) == (final["success_rate"], final["mean_return"])


def test_make_eval_run_takes_the_task_from_the_checkpoint(user_repo: UserRepo) -> None:
    run_dir = user_repo.ensure_run("attitude")
    result = user_repo.run(with_args(["make", "eval", f"RUN={run_dir}"], EVAL_BUDGET)).check()
    report, own = metrics_of(wrote_dir(result)), metrics_of(run_dir / "eval")
    assert report["task"]["name"] == "attitude"
    # on the run's own test starts (the seed it trained with, 3 for the README's command), so its own numbers
    assert (report["seed"], report["success_rate"]) == (own["seed"], own["success_rate"])
    refused = user_repo.run(with_args(["make", "eval", "TASK=position", f"RUN={run_dir}"], EVAL_BUDGET))
    assert refused.returncode == 2 and "holds a policy of task attitude" in refused.stderr


@STANDALONE
def test_make_eval_on_a_clone_without_runs_says_it_uses_the_shipped_policy(tmp_path: Path) -> None:
    repo = UserRepo(make_copy(tmp_path))
    for task in ("position", "attitude", "endpoint"):
        result = repo.run(with_args(["make", "eval", f"TASK={task}"], EVAL_BUDGET)).check()
        assert result.lines[0] == (
            f"no run of task {task} under outputs/: evaluating the shipped policy ddpg_uav/policies/{task}.pt"
        )
        report_dir = wrote_dir(result)
        assert report_dir.parent == repo.root / "outputs" / "eval" / task
        report = metrics_of(report_dir)
        assert report["policy"] == "shipped" and report["shipped"]
    assert not any((repo.root / "ddpg_uav" / "policies").glob("*/"))  # nothing written into the package


@STANDALONE
def test_make_export_on_a_clone_without_runs_exports_the_shipped_policy(tmp_path: Path) -> None:
    repo = UserRepo(make_copy(tmp_path))
    result = repo.run(["make", "export", "TASK=position"], timeout=300).check()
    assert result.lines[0] == "no run of task position under outputs/: exporting the shipped policy " + (
        "ddpg_uav/policies/position.pt"
    )
    out = wrote_dir(result)
    assert out.parent == repo.root / "outputs" / "export" / "position"
    assert sorted(p.name for p in out.iterdir()) == ["policy.json", "policy.onnx", "policy.pt2"]
    spec = json.loads((out / "policy.json").read_text())
    assert spec["source_sha256"] == _digest(repo.root / "ddpg_uav" / "policies" / "position.pt")


def test_the_commands_left_the_suites_venv_installing_this_repo(user_repo: UserRepo, tmp_path: Path) -> None:
    """No documented command reinstalled the shared .venv/ from a temporary copy."""
    probe = subprocess.run(
        [str(REPO / ".venv" / "bin" / "python"), "-c", "import ddpg_uav; print(ddpg_uav.__file__)"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert probe.returncode == 0 and Path(probe.stdout.strip()).parent == REPO / "ddpg_uav", probe.stdout + probe.stderr
