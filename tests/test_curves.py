"""The learning-curves figure (ddpg_uav.bench.curves): every recorded run's validation curve, one panel per
configuration, and the command's refusals."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ddpg_uav.bench import curves
from ddpg_uav.bench.tradeoff import RecordedRun

REPO = Path(__file__).resolve().parent.parent


def _bench(path: Path, runs: list[dict]) -> Path:
    path.write_text(json.dumps({"runs": runs}))
    return path


def test_one_panel_per_configuration_one_line_per_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    drawn: list[tuple[list[RecordedRun], str]] = []
    monkeypatch.setattr(curves, "draw", lambda runs, title, out: drawn.append((list(runs), title)))
    runs = [
        {"command": 'make train TASK=endpoint ARGS="seed=0"', "validation_success": [[5000, 0.1], [10000, 0.5]]},
        {"command": 'make train TASK=endpoint ARGS="seed=1"', "validation_success": [[5000, 0.2]]},
        {"command": 'make train TASK=endpoint ARGS="seed=0 agent.actor_lr=3e-4"'},
    ]
    curves.main([str(_bench(tmp_path / "b.json", runs)), "--out", str(tmp_path / "x.png"), "--title", "T"])
    ((got, title),) = drawn
    assert title == "T"
    assert [(r.config, r.seed, len(r.validation)) for r in got] == [
        ("default", 0, 2),
        ("default", 1, 1),
        ("agent.actor_lr=3e-4", 0, 0),
    ]


def test_the_published_endpoint_curves_draw(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "endpoint_learning.png"
    published = REPO / "bench" / "amd-epyc-avx2" / "endpoint_potential.json"
    curves.main([str(published), "--out", str(out), "--title", "Endpoint task"])
    assert out.stat().st_size > 20_000
    printed = capsys.readouterr().out
    assert "29 runs (29 with a curve) in 6 configurations" in printed and f"wrote {out}" in printed


def test_a_curve_that_starts_a_longer_one_of_its_seed_is_drawn_once() -> None:
    """A shorter budget of the same run (or the run a longer one resumed) is the longer curve's start."""
    short = RecordedRun("c", 1.2, 9.0, ((5000, 0.1), (10000, 0.5)), 0)
    longer = RecordedRun("c", 1.1, 8.0, ((5000, 0.1), (10000, 0.5), (15000, 0.9)), 0)
    other_seed = RecordedRun("c", 1.2, 9.0, ((5000, 0.1), (10000, 0.5)), 1)
    forked = RecordedRun("c", 1.3, 9.0, ((5000, 0.1), (10000, 0.6), (15000, 0.7)), 0)
    bare = RecordedRun("c", None, None, (), 0)
    assert curves.longest_curves([short, longer, other_seed, forked, bare]) == [longer, other_seed, forked]


def test_files_without_curves_are_refused_in_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bare = _bench(tmp_path / "bare.json", [{"command": 'make train TASK=endpoint ARGS="seed=0"'}])
    with pytest.raises(SystemExit) as info:
        curves.main([str(bare), "--out", str(tmp_path / "x.png")])
    assert info.value.code == 2
    assert f"no recorded run in {bare} has a validation_success curve" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        curves.main([str(tmp_path / "missing.json")])
    assert "no such file" in capsys.readouterr().err
    assert not (tmp_path / "x.png").exists()
