"""Benchmark helpers (ddpg_uav.bench.training): progress-line parsing and the time-to-threshold reading.
No timings are asserted; the benchmarks themselves are commands (python -m ddpg_uav.bench)."""

from __future__ import annotations

import sys

import pytest

from ddpg_uav.bench.training import OURS_QUIET, first_crossing, parse_progress, run_process
from ddpg_uav.config import to_plain, validate

# the position default before 2026-12-20, under which every published equal row ran (docs/results.md's prefix)
POSITION_DEFAULT_BEFORE = ("task.step_turn_obs=false", "task.w_overload=0.5", "agent.smooth_temporal=0")


def test_parse_progress_reads_both_programs_lines() -> None:
    lines = [
        (1.0, "step 1000/5000 | episodes 2 | steps/s 300 | return -1.00 | success 0.50 | critic 1e-05"),
        (2.0, "step 2000/5000 | success 0.97"),  # the SB3 runner's format
        (2.5, "step 2500/5000 | episodes 3 | steps/s 300"),  # no success yet: skipped
        (3.0, "done: 5000 steps"),
    ]
    assert parse_progress(lines) == [(1.0, 1000, 0.50), (2.0, 2000, 0.97)]


def test_first_crossing_time_steps_and_hold() -> None:
    curve = [(1.0, 1000, 0.2), (2.0, 2000, 0.95), (3.0, 3000, 0.85), (4.0, 4000, 0.96)]
    hit = first_crossing(curve, 0.95)
    assert (hit["seconds"], hit["steps"], hit["final_success"], hit["max_success"]) == (2.0, 2000, 0.96, 0.96)
    assert abs(hit["held_fraction"] - 2 / 3) < 1e-12
    never = first_crossing(curve[:1], 0.95)
    assert never["seconds"] is None and never["held_fraction"] is None and never["final_success"] == 0.2


def test_run_process_returns_lines_code_and_peak_rss() -> None:
    res = run_process([sys.executable, "-c", "print('a'); print('b')"], timeout_s=60)
    assert res["returncode"] == 0 and [t for _, t in res["lines"]] == ["a", "b"]
    assert res["peak_rss_bytes"] > 0 and res["wall_s"] > 0


def test_equal_settings_arguments_fix_threads_only_when_asked() -> None:
    """Each program at its defaults: ours train.torch_threads=0 (automatic), SB3 without --threads (torch's
    default); a thread count forces it on both sides. Everything else is the same on both sides."""
    from ddpg_uav.bench.__main__ import _equal_arguments

    ours, sb3 = _equal_arguments(64, 500, None)
    assert "train.torch_threads=0" in ours and "--threads" not in sb3
    ours1, sb31 = _equal_arguments(64, 500, 1)
    assert "train.torch_threads=1" in ours1 and sb31[-2:] == ["--threads", "1"]
    assert [o for o in ours if "torch_threads" not in o] == [o for o in ours1 if "torch_threads" not in o]
    assert "agent.hidden_sizes=[64,64]" in ours and sb3[sb3.index("--hidden") + 1 : sb3.index("--hidden") + 3] == [
        "64",
        "64",
    ]


def test_equal_settings_compose_plain_ddpg_as_the_published_rows_ran(compose_config) -> None:
    """The position task's default (CAPS's temporal term, the resolution entry) stays out of the comparison with
    SB3: ours composes what the published rows' command composed under the default before 2026-12-20."""
    from ddpg_uav.bench.__main__ import _equal_arguments

    ours, _ = _equal_arguments(256, 20_000, None)
    named = {o.split("=")[0] for o in POSITION_DEFAULT_BEFORE} | {"train.mirror_transitions"}
    published = [o for o in ours if o.split("=")[0] not in named]
    got = validate(compose_config("task=position", *OURS_QUIET, *ours, package_defaults=False))
    then = validate(
        compose_config("task=position", *POSITION_DEFAULT_BEFORE, *OURS_QUIET, *published, package_defaults=False)
    )
    assert to_plain(got) == to_plain(then)
    assert got.agent.extras.smooth_temporal == 0 and not got.task.step_turn_obs and got.train.mirror_transitions


def test_equal_settings_interleave_the_bfloat16_runs_and_report_their_ratios(monkeypatch) -> None:
    """--bfloat16: per repeat ours float32, ours at agent.precision=bfloat16, SB3; the ratios are of those runs."""
    from ddpg_uav.bench import __main__ as bench

    walls = iter([10.0, 6.0, 20.0, 12.0, 6.0, 24.0])
    calls: list[list[str]] = []

    def fake_run(cmd: list[str], timeout_s: float) -> dict:
        calls.append(cmd)
        return {"returncode": 0, "wall_s": next(walls), "lines": []}

    monkeypatch.setattr(bench.training, "run_process", fake_run)
    monkeypatch.setattr(bench.training, "temp_run_dir", lambda: "/tmp/unused")
    loop = {"acting": 1.0, "env_step": 2.0, "buffer_write": 0.5, "updates": 5.0, "periodic": 0.5, "updates_count": 9}
    monkeypatch.setattr(bench.training, "loop_times", lambda run_dir: dict(loop))
    row = bench.equal_settings(500, 2, None, [64], 60.0, bfloat16=True)["by_hidden"]["[64,64]"]
    kinds = ["sb3" if "ddpg_uav.bench.sb3" in c else "bf16" if bench.BFLOAT16 in c else "fp32" for c in calls]
    assert kinds == ["fp32", "bf16", "sb3"] * 2
    assert row["ratio_ours_over_sb3"]["median"] == 0.5 and row["ratio_ours_bfloat16_over_sb3"]["median"] == 0.275
    assert row["ratio_bfloat16_over_float32"]["median"] == 0.55
    # without the 4 s of acting, env steps, buffer writes and periodic work: (10 - 4) / 20 and (12 - 4) / 24
    assert row["ratio_ours_updates_and_start_over_sb3"]["median"] == pytest.approx((6 / 20 + 8 / 24) / 2)
    assert row["ratio_ours_bfloat16_updates_and_start_over_sb3"]["median"] == pytest.approx((2 / 20 + 2 / 24) / 2)
    assert row["ours_loop_time_s"] == loop
    assert "without these three and the periodic work: /SB3 0.32 [0.30-0.33]" in "\n".join(
        bench._equal_lines({"steps": 500, "repeats": 2, "torch_threads": "default", "by_hidden": {"[64,64]": row}})
    )


def test_loop_times_are_read_from_a_finished_run_and_a_missing_report_is_named(tmp_path) -> None:
    import json

    from ddpg_uav.bench import training

    (tmp_path / "eval").mkdir()
    (tmp_path / "eval" / "metrics.json").write_text(json.dumps({"train_loop_time_s": {"updates": 1.5}}))
    assert training.loop_times(str(tmp_path)) == {"updates": 1.5}
    with pytest.raises(RuntimeError, match=r"our run left no loop times in .*nowhere/eval/metrics.json"):
        training.loop_times(str(tmp_path / "nowhere"))


def test_busy_neighbour_runs_only_inside_its_block() -> None:
    from ddpg_uav.bench.__main__ import _BusyNeighbour

    busy = _BusyNeighbour()
    with busy:
        assert busy.proc.poll() is None
    assert busy.proc.poll() is not None


def test_update_timing_has_bfloat16_caps_and_kernel_rows_beside_float32() -> None:
    import torch

    from ddpg_uav.bench.agent import time_updates
    from ddpg_uav.training.loop import flush_denormal_enabled

    threads, flushing = torch.get_num_threads(), flush_denormal_enabled()
    row = time_updates([8], batch_size=8, threads=threads + 1, updates=2, repeats=1)
    assert (torch.get_num_threads(), flush_denormal_enabled()) == (threads, flushing)  # the caller's, back
    assert {"update", "update (bfloat16)", "update (autograd)", "minimal eager baseline"} <= set(row["ways"])
    assert row["bfloat16_over_float32_median"] > 0 and isinstance(row["native_bfloat16"], bool)
    assert {"update (CAPS, manual)", "update (CAPS, autograd)"} <= set(row["ways"])
    assert row["caps_manual_over_autograd_median"] > 0
    assert {"update (torch kernels)", "update (oneDNN hidden layers)"} <= set(row["ways"])
    assert row["onednn_over_torch_kernels_median"] > 0
    assert "update (bfloat16)" not in time_updates([8], 8, 1, 2, 1, bfloat16=False)["ways"]


def test_figure_bench_times_both_ways() -> None:
    from ddpg_uav.bench.figure import figure_costs

    costs = figure_costs(pairs=1, gap=0.0, warmup=0.0)
    assert set(costs) == {"inline", "worker"}
    assert all(len(v) == 1 and v[0] > 0 for v in costs.values())
