"""The package's modules import one way: each from its own layer and the layers below it, never upward, and
without cycles. A failure names the import that breaks the rule (module, line, target and both layers)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "ddpg_uav"

# Bottom up. A module may import from its own layer (no cycle) and any layer listed before it.
LAYERS: list[tuple[str, tuple[str, ...]]] = [
    ("errors and files", ("ddpg_uav.errors", "ddpg_uav.files")),
    (
        "flight model and envs",
        (
            "ddpg_uav.sim",
            "ddpg_uav.envs",
            "ddpg_uav.reference.optimum",
            "ddpg_uav.reference.optimal_control",
            "ddpg_uav.reference.climb_times",
            "ddpg_uav.reference.climb_baselines",
            "ddpg_uav.reference.capture",
            "ddpg_uav.evaluation.trajectory",
            "ddpg_uav.evaluation.acmi",
            "ddpg_uav.evaluation.video",
            "ddpg_uav.evaluation.plotting",
            "ddpg_uav.jsbsim",
        ),
    ),
    ("agent", ("ddpg_uav.agent",)),
    ("config", ("ddpg_uav.config",)),
    ("tasks", ("ddpg_uav.tasks", "ddpg_uav.reference.baselines", "ddpg_uav.reference.guidance")),
    (
        "run dir and checkpoints",
        ("ddpg_uav.training.layout", "ddpg_uav.training.checkpoint", "ddpg_uav.training.resume", "ddpg_uav.policies"),
    ),
    (
        "trainer and evaluation",
        (
            "ddpg_uav.training.loop",
            "ddpg_uav.training.run",
            "ddpg_uav.training.state",
            "ddpg_uav.training.factories",
            "ddpg_uav.training.stop_rules",
            "ddpg_uav.training.outputs",
            "ddpg_uav.training.validation",
            "ddpg_uav.training.end_of_run",
            "ddpg_uav.training.phase_times",
            "ddpg_uav.evaluation.episodes",
            "ddpg_uav.evaluation.report",
            "ddpg_uav.evaluation.by_motion",
            "ddpg_uav.evaluation.figure_worker",
            "ddpg_uav.evaluation.across_seeds",
            "ddpg_uav.evaluation.seed_records",
            "ddpg_uav.training.seed_group",
        ),
    ),
    ("what the commands share", ("ddpg_uav.cli.common",)),
    ("commands", ("ddpg_uav.cli", "ddpg_uav.bench")),
]


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


WINGS = ("ddpg_uav.sim", "ddpg_uav.reference", "ddpg_uav.training", "ddpg_uav.evaluation", "ddpg_uav.cli")


def layer_of(module: str) -> int:
    if module in WINGS:  # a wing's __init__ holds its docstring only, below every layer
        assert not imports_of(module), f"{module}/__init__.py imports: a wing's package imports nothing"
        return 0
    for index, (_, prefixes) in enumerate(LAYERS):
        if any(module == p or module.startswith(p + ".") for p in prefixes):
            return index
    raise AssertionError(f"{module} belongs to no layer: add it to LAYERS in {Path(__file__).name}")


def imports_of(module: str) -> list[tuple[int, str, list[str]]]:
    """(line, imported ddpg_uav module, names taken from it) of every import in the module, function-level
    ones included (a lazy import is still a dependency)."""
    tree = ast.parse(MODULES[module].read_text())
    found = []
    package = module if MODULES[module].name == "__init__.py" else module.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name, []) for a in node.names if a.name.startswith("ddpg_uav.")]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            if not (base == "ddpg_uav" or base.startswith("ddpg_uav.")):
                continue
            names = [a.name for a in node.names]
            submodules = [f"{base}.{n}" for n in names if f"{base}.{n}" in MODULES]
            if submodules:  # from ddpg_uav.evaluation import plotting
                found += [(node.lineno, s, []) for s in submodules]
            else:
                found.append((node.lineno, base, names))
    return found


LIBRARY = [m for m in MODULES if m != "ddpg_uav"]  # the package root is the public facade over every layer


def upward_imports(module: str, imports: list[tuple[int, str, list[str]]]) -> list[str]:
    """One line per import of ``module`` that reaches a higher layer."""
    mine = layer_of(module)
    return [
        f"{MODULES[module].relative_to(PACKAGE.parent)}:{line} imports {target} (layer {layer_of(target)}, "
        f"{LAYERS[layer_of(target)][0]}) from layer {mine} ({LAYERS[mine][0]})"
        for line, target, _ in imports
        if target != "ddpg_uav" and layer_of(target) > mine
    ]


@pytest.mark.parametrize("module", LIBRARY)
def test_imports_go_down_the_layers(module: str) -> None:
    assert upward_imports(module, imports_of(module)) == []


def is_command(module: str) -> bool:
    """A module a user runs: it has ``if __name__ == "__main__"``."""
    tree = ast.parse(MODULES[module].read_text())
    return any(
        isinstance(node, ast.If) and isinstance(node.test, ast.Compare) and ast.unparse(node.test.left) == "__name__"
        for node in tree.body
    )


# The figure worker is started by the training loop as a process of its own (``python -m``), not by a user.
WORKER_ENTRIES = {"ddpg_uav.evaluation.figure_worker"}


def test_only_cli_and_bench_modules_are_commands() -> None:
    commands = {m for m in LIBRARY if is_command(m)}
    outside = sorted(m for m in commands - WORKER_ENTRIES if not m.startswith(("ddpg_uav.cli.", "ddpg_uav.bench")))
    assert outside == [], f"library modules that are commands (move their command line into cli/): {outside}"
    assert "ddpg_uav.cli.train" in commands and "ddpg_uav.cli.common" not in commands


def test_no_command_imports_another_command() -> None:
    """Outside bench/ (whose benchmarks drive each other), a command shares code through cli.common or the
    library, never by importing another command."""
    found = [
        f"{m}:{line} imports the command {target}"
        for m in LIBRARY
        if m.startswith("ddpg_uav.cli.") and is_command(m)
        for line, target, _ in imports_of(m)
        if target in MODULES and target != m and is_command(target)
    ]
    assert found == []


def test_no_import_cycle() -> None:
    graph = {
        m: sorted({t for _, t, _ in imports_of(m) if t in MODULES and t != m and t != "ddpg_uav"}) for m in LIBRARY
    }
    state: dict[str, str] = {}

    def visit(node: str, path: list[str]) -> None:
        state[node] = "open"
        for nxt in graph.get(node, []):
            if state.get(nxt) == "open":
                cycle = path[path.index(nxt) :] + [nxt] if nxt in path else [node, nxt]
                raise AssertionError("import cycle: " + " -> ".join(cycle))
            if nxt not in state:
                visit(nxt, [*path, nxt])
        state[node] = "done"

    for module in graph:
        if module not in state:
            visit(module, [module])


def test_the_walker_finds_imports_and_flags_an_upward_one() -> None:
    """Not vacuous: it sees the trainer imported by the commands' shared part, a lazy import inside a function, and it
    reports an upward edge with its line."""
    assert "ddpg_uav.training.loop" in {t for _, t, _ in imports_of("ddpg_uav.cli.common")}
    assert "ddpg_uav.training.checkpoint" in {
        t for _, t, _ in imports_of("ddpg_uav.policies")
    }  # inside export_policy()
    (line,) = upward_imports("ddpg_uav.config", [(7, "ddpg_uav.cli.train", ["main"])])
    assert line.startswith("ddpg_uav/config.py:7 imports ddpg_uav.cli.train (layer 8, commands) from layer 3")
