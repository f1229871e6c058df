"""The house rules of the package's layout (issue "The house in wings"): a few modules at the root and the rest in
wings, no two module names a reader could confuse, no class over 300 lines and no function over 60, and the paper's
DDPG readable in one short file. A failure names the file and the rule."""

from __future__ import annotations

import ast
import re
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "ddpg_uav"
MODULE_FILES = sorted(p for p in PACKAGE.rglob("*.py") if "__pycache__" not in p.parts)
MAX_ROOT_MODULES = 8
MAX_CLASS_LINES, MAX_FUNCTION_LINES = 300, 60
MAX_DDPG_LINES = 400


ENDINGS = (("ies", "y"), ("ation", ""), ("ion", ""), ("er", ""), ("ing", ""), ("s", ""), ("e", ""))


def stems(name: str) -> set[str]:
    """A module name and the name less each ending that makes near-twins of one word (train / trainer, policy /
    policies, evaluate / evaluation), keeping stems of four letters or more."""
    cut = {name[: -len(end)] + new for end, new in ENDINGS if name.endswith(end) and len(name) - len(end) >= 4}
    return {name} | cut


def near_twins(names: list[str]) -> list[tuple[str, str]]:
    """Pairs of distinct names with one stem, or one the other plus ``_<more>`` (loop / loop_times)."""
    found = []
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            if a != b and (stems(a) & stems(b) or a.startswith(b + "_") or b.startswith(a + "_")):
                found.append((a, b))
    return found


def spans(path: Path) -> list[tuple[str, str, int]]:
    """(kind, qualified name, lines) of every class and function in a module, decorators excluded."""
    found = []

    def walk(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
                kind = "class" if isinstance(child, ast.ClassDef) else "function"
                assert child.end_lineno is not None
                found.append((kind, prefix + child.name, child.end_lineno - child.lineno + 1))
                walk(child, f"{prefix}{child.name}.")
            else:
                walk(child, prefix)

    walk(ast.parse(path.read_text()), "")
    return found


def test_at_most_eight_modules_at_the_package_root() -> None:
    root = sorted(p.name for p in PACKAGE.glob("*.py"))
    assert len(root) <= MAX_ROOT_MODULES, f"{len(root)} modules at ddpg_uav/: {root}; move some into a wing"


def test_no_module_name_has_a_near_twin() -> None:
    """Across the whole package, benchmarks aside (bench/<x>.py is named after the x it measures)."""
    names = sorted({p.stem for p in MODULE_FILES if p.stem != "__init__" and "bench" not in p.parts})
    counted = [p.stem for p in MODULE_FILES if p.stem != "__init__" and "bench" not in p.parts]
    same = sorted({n for n in counted if counted.count(n) > 1})
    assert same == [], f"module names used twice: {same}"
    assert near_twins(names) == []


def test_the_near_twin_rule_sees_the_classic_pairs() -> None:
    assert near_twins(["train", "trainer", "evaluate", "evaluation", "policy", "policies", "loop", "loop_times"]) == [
        ("train", "trainer"),
        ("evaluate", "evaluation"),
        ("policy", "policies"),
        ("loop", "loop_times"),
    ]
    assert near_twins(["report", "reproduce", "robustness", "checkpoint", "resume"]) == []


def test_no_class_over_300_lines_and_no_function_over_60() -> None:
    too_long = [
        f"{p.relative_to(PACKAGE.parent)}: {kind} {name} has {lines} lines"
        for p in MODULE_FILES
        for kind, name, lines in spans(p)
        if lines > (MAX_CLASS_LINES if kind == "class" else MAX_FUNCTION_LINES)
    ]
    assert too_long == []


def test_the_span_walker_counts_nested_definitions() -> None:
    source = "class A:\n    def f(self):\n        def g():\n            pass\n        return g\n"
    tmp = PACKAGE.parent / "tests" / "_spans_probe.py"
    try:
        tmp.write_text(source)
        assert spans(tmp) == [("class", "A", 5), ("function", "A.f", 4), ("function", "A.f.g", 2)]
    finally:
        tmp.unlink()


def test_the_papers_ddpg_fits_in_one_short_file() -> None:
    lines = (PACKAGE / "agent" / "ddpg.py").read_text().count("\n")
    assert lines <= MAX_DDPG_LINES, f"agent/ddpg.py has {lines} lines; the speed paths belong in agent/fast/"


def test_every_wing_says_what_it_holds() -> None:
    for init in sorted(PACKAGE.glob("*/__init__.py")):
        doc = ast.get_docstring(ast.parse(init.read_text()))
        assert doc and re.match(r"[A-Z]", doc), f"{init.relative_to(PACKAGE.parent)} has no docstring"
