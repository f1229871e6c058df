"""Seeds side by side (``train.num_seeds``, ``ddpg_uav.training.seed_group``): each member is the single run of its
seed, in a run dir of its own; one process, one batched update.

Tolerance of a member against the single run of its seed: the batched products round in another order (see
tests/test_members.py), and here the rounding also reaches the actions flown and so the transitions stored. A
member is held to the larger of ``ATOL`` and 4x the distance a single run started one ulp off goes from the
single run in the same updates, measured in the same test; a shared buffer, a wrong seed or a missed update
parts by far more.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import torch
from test_members import _max_difference, _one_ulp_up, _tensors  # nested tensors; a run one ulp off
from test_resume import _wait_for  # a training subprocess reaching a point

from ddpg_uav.config import Config, validate
from ddpg_uav.errors import CheckpointError, ConfigError, NumericalFault
from ddpg_uav.policies import load_policy
from ddpg_uav.training.checkpoint import load_checkpoint
from ddpg_uav.training.layout import member_dir
from ddpg_uav.training.loop import Trainer, train
from ddpg_uav.training.seed_group import SeedGroup, train_seeds

ATOL = 1e-5
# The position task's default (conf/tuned/position.yaml: CAPS's temporal term, 3-step returns, mirrored
# transitions, 4 envs, 1000 warm-up transitions), cut to 104 updates after the warm-up and small evaluations,
# no figures drawn.
SMALL = [
    "task=position",
    "train.total_steps=1100",
    "train.eval_every=1100",
    "train.eval_episodes=10",
    "train.checkpoint_every=100000",
    "train.torch_threads=1",
    "train.progress=false",
    "eval.episodes=10",
    "eval.num_envs=10",
    "eval.figures=false",  # the tests compare tensors and reports, not pictures
]


def _config(compose_config: Callable[..., Any], *overrides: str) -> Config:
    return validate(compose_config(*SMALL, *overrides, package_defaults=False))


def _checkpoint_tensors(run_dir: Path, name: str = "latest.pt") -> dict[str, torch.Tensor]:
    return dict(_tensors(load_checkpoint(run_dir / "checkpoints" / name)))


def _assert_equal_runs(a: Path, b: Path) -> None:
    for name in ("latest.pt", "best.pt"):
        ta, tb = _checkpoint_tensors(a, name), _checkpoint_tensors(b, name)
        assert ta.keys() == tb.keys(), name
        different = [k for k in ta if not torch.equal(ta[k], tb[k])]
        assert different == [], f"{name}: {different[:5]}"


def test_one_seed_is_the_single_run_bit_for_bit(compose_config: Callable[..., Any], tmp_path: Path) -> None:
    train(_config(compose_config, "seed=5"), tmp_path / "plain")
    train(_config(compose_config, "seed=5", "train.num_seeds=1"), tmp_path / "one")
    _assert_equal_runs(tmp_path / "plain", tmp_path / "one")


def _agent_difference(a: Path, b: Path) -> float:
    """The largest difference between two runs' final agents (every weight, target and Adam moment)."""
    load = (load_checkpoint(run / "checkpoints" / "latest.pt")["agent"] for run in (a, b))
    return _max_difference(*load)


def test_each_member_follows_the_single_run_of_its_seed(compose_config: Callable[..., Any], tmp_path: Path) -> None:
    """Five members against five single runs, 104 updates each after the warm-up, to float32 rounding: no further
    than ``ATOL`` or 4x as far as the single run started one ulp off parts from itself (Adam carries rounding
    at a noise-level gradient to +-lr per step, tests/test_members.py). Every member's dir is a run dir of the
    single layout, and the parent dir gets the members' table."""
    group_dir = tmp_path / "group"
    summary = train_seeds(_config(compose_config, "seed=20", "train.num_seeds=5"), group_dir)
    assert summary.seeds == [20, 21, 22, 23, 24] and not summary.failed
    for seed in summary.seeds:
        single, nudged = tmp_path / f"single_{seed}", tmp_path / f"nudged_{seed}"
        train(_config(compose_config, f"seed={seed}"), single)
        off_by_one_ulp = Trainer(_config(compose_config, f"seed={seed}"), nudged)
        _one_ulp_up(off_by_one_ulp.agent)
        off_by_one_ulp.run()
        member = member_dir(group_dir, seed)
        ours = load_checkpoint(member / "checkpoints" / "latest.pt")
        assert ours["config"]["seed"] == seed and ours["config"]["train"]["num_seeds"] == 1
        assert ours["progress"]["step"] == 1100
        allowed = max(ATOL, 4 * _agent_difference(nudged, single))
        assert _agent_difference(member, single) <= allowed, f"seed {seed}"
        steps = [s["step"].item() for s in ours["agent"]["critic_optimizer"]["state"].values()]
        assert steps == [104.0] * len(steps)  # 26 vector steps of 4 updates from step 1000 on
        assert (member / "eval" / "metrics.json").is_file() and (member / ".hydra" / "config.yaml").is_file()
        assert list(member.glob("events.out.tfevents.*"))
        load_policy(member)  # make eval RUN= / load_policy read a member as a run
    table = json.loads((group_dir / "members.json").read_text())
    assert [row["seed"] for row in table["per_seed"]] == summary.seeds
    assert all(row["status"] == "ok" for row in table["per_seed"])
    assert table["summary"]["seeds"] == 5 and "| 24 |" in (group_dir / "members.md").read_text()
    with pytest.raises(CheckpointError, match="side by side: give one member's run dir"):
        load_policy(group_dir)
    manifest = json.loads((group_dir / "seed_group.json").read_text())
    assert manifest["seeds"] == summary.seeds and manifest["config"]["train"]["num_seeds"] == 5


def test_a_numerical_fault_stops_its_member_only(
    compose_config: Callable[..., Any], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    group = SeedGroup(_config(compose_config, "seed=0", "train.num_seeds=3", "train.total_steps=200"), tmp_path)
    faulty = group.trainers[1]
    calls = {"n": 0}
    action_from = faulty.action_from

    def fails_on_the_tenth(mean: Any) -> Any:
        calls["n"] += 1
        if calls["n"] == 10:
            raise NumericalFault("non-finite action at step 36: training stopped; no checkpoint was written yet")
        return action_from(mean)

    monkeypatch.setattr(faulty, "action_from", fails_on_the_tenth)
    summary = group.run()
    assert summary.failed and list(summary.errors) == [1] and "non-finite action" in summary.errors[1]
    assert summary.summaries[0] is not None and summary.summaries[2] is not None and summary.summaries[1] is None
    rows = json.loads((tmp_path / "members.json").read_text())["per_seed"]
    assert [r["status"] for r in rows] == ["ok", "numerical fault", "ok"]


@pytest.mark.parametrize(
    ("override", "named"),
    [
        ("train.num_seeds=0", "train.num_seeds must be >= 1"),
        ("agent.extras.smooth_spatial=0.1", "agent.extras.smooth_spatial > 0 (CAPS's spatial term)"),
        ("agent.batch_norm=true", "agent.batch_norm=true"),
    ],
)
def test_what_members_cannot_do_is_refused_in_one_line(
    compose_config: Callable[..., Any], override: str, named: str
) -> None:
    extra = [] if override.startswith("train.num_seeds") else ["train.num_seeds=2"]
    with pytest.raises(ConfigError) as err:
        _config(compose_config, *extra, override)
    assert named in str(err.value) and "\n" not in str(err.value)


@pytest.mark.slow
def test_sigkill_then_resume_of_the_group_matches_uninterrupted(
    compose_config: Callable[..., Any], tmp_path: Path
) -> None:
    """Two members killed (SIGKILL) after their first checkpoint; ``train.resume=<parent dir>`` continues both, and
    every checkpoint tensor of each member ends equal to an uninterrupted group's."""
    args = [*SMALL, "seed=7", "train.num_seeds=2", "train.total_steps=2400", "train.checkpoint_every=1200"]
    reference = tmp_path / "reference"
    train_seeds(validate(compose_config(*args, package_defaults=False)), reference)
    run_dir = tmp_path / "run"
    first = subprocess.Popen(
        [sys.executable, "-m", "ddpg_uav.cli.train", *args, f"hydra.run.dir={run_dir}"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
    )
    latest = [member_dir(run_dir, s) / "checkpoints" / "latest.pt" for s in (7, 8)]
    _wait_for(lambda: all(p.is_file() for p in latest), first, "both members' first checkpoint", timeout=240)
    first.send_signal(signal.SIGKILL)
    first.communicate()
    assert first.returncode == -signal.SIGKILL
    steps = {load_checkpoint(p)["progress"]["step"] for p in latest}
    assert steps == {1200}
    second = subprocess.run(
        [sys.executable, "-m", "ddpg_uav.cli.train", "task=position", f"train.resume={run_dir}"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=300,
    )
    assert second.returncode == 0, second.stderr[-3000:]
    assert f"resuming {member_dir(run_dir, 7)} at step 1200" in second.stdout
    for seed in (7, 8):
        _assert_equal_runs(member_dir(run_dir, seed), member_dir(reference, seed))
    assert (run_dir / "members.md").is_file()
