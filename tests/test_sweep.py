"""Sweeps: a real Hydra multirun through the joblib launcher (and through a real local Ray head when the
`cluster` extra is installed) writes complete job dirs, survives a job that fails, aggregates, and a rerun
into the same sweep dir trains nothing; plus the job bookkeeping of ddpg_uav.cli.sweep in-process."""

from __future__ import annotations

import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from ddpg_uav import errors
from ddpg_uav.cli import sweep
from ddpg_uav.evaluation import across_seeds
from ddpg_uav.training import layout

# Tiny budget: 120 transitions, episodes of 20 decisions (so the rolling success rate gets logged), no
# in-loop evaluation, one final checkpoint, no figures; two jobs in parallel on this machine's two cores.
TINY = [
    "tuned=none",
    "task=position",
    "task.max_steps=20",
    "train.success_window=4",
    "train.total_steps=120",
    "train.num_envs=4",
    "train.log_every=20",
    "train.eval_every=100000",
    "train.eval_episodes=2",
    "train.checkpoint_every=100000",
    "train.progress=false",
    "train.torch_threads=1",
    "agent.batch_size=16",
    "agent.buffer_size=500",
    "agent.hidden_sizes=[16,16]",
    "eval.episodes=4",
    "eval.num_envs=4",
    "eval.figure_episodes=1",
    "eval.figures=false",
]


def run_sweep(sweep_dir: Path, *overrides: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "ddpg_uav.cli.sweep", "-m", *TINY, *overrides, f"hydra.sweep.dir={sweep_dir}"],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )


def assert_complete(job: Path) -> None:
    assert (job / ".hydra" / "config.yaml").is_file()
    assert list(job.glob("events.out.tfevents.*")), f"{job}: no TensorBoard events"
    assert (job / "checkpoints" / "latest.pt").is_file()
    assert (job / "eval" / "metrics.json").is_file()
    assert layout.read_status(job)["status"] == "completed"


@pytest.fixture(scope="module")
def joblib_sweep(tmp_path_factory) -> tuple[Path, subprocess.CompletedProcess]:
    """Seeds 0, 1 x agent.tau 0.5 (trains) and 5.0 (invalid: fails at validation, before any work)."""
    pytest.importorskip("hydra_plugins.hydra_joblib_launcher", reason="the `sweep` extra is not installed")
    sweep_dir = tmp_path_factory.mktemp("sweep") / "multirun"
    proc = run_sweep(
        sweep_dir, "seed=range(2)", "agent.tau=0.5,5.0", "hydra/launcher=joblib", "hydra.launcher.n_jobs=2"
    )
    return sweep_dir, proc


def test_joblib_sweep_writes_complete_job_dirs(joblib_sweep) -> None:
    sweep_dir, proc = joblib_sweep
    assert (sweep_dir / "multirun.yaml").is_file()
    # job numbers follow Hydra's cartesian order: seed-major, so 0 and 2 are tau=0.5
    for num, seed in (("0", 0), ("2", 1)):
        job = sweep_dir / num
        assert_complete(job)
        assert OmegaConf.load(job / ".hydra" / "config.yaml").seed == seed
    assert "run dir:" in proc.stdout


def test_failed_job_does_not_stop_the_others_and_is_recorded(joblib_sweep) -> None:
    sweep_dir, proc = joblib_sweep
    assert proc.returncode != 0  # Hydra reports the failure once every job of the batch has run
    assert "agent.tau must be in (0, 1]" in proc.stderr
    for num in ("1", "3"):
        status = layout.read_status(sweep_dir / num)
        assert status["status"] == "failed"
        assert status["error"].startswith("ConfigError: agent.tau must be in (0, 1], got 5.0")
        assert "agent.tau=5.0" in status["overrides"]
        assert not (sweep_dir / num / "checkpoints").exists()


def test_sweep_aggregates_and_names_the_failed_jobs(joblib_sweep) -> None:
    sweep_dir, _ = joblib_sweep
    result = across_seeds.aggregate(sweep_dir)
    rows = {r["group"]: r for r in result["rows"]}
    assert set(rows) == {"agent.tau=0.5", "agent.tau=5.0"}
    assert rows["agent.tau=0.5"]["seeds"] == 2 and rows["agent.tau=0.5"]["failed"] == 0
    assert rows["agent.tau=5.0"]["seeds"] == 0 and rows["agent.tau=5.0"]["failed"] == 2
    out = sweep_dir / "aggregate"
    for name in ("summary.csv", "summary.md", "jobs.csv", "learning_curves.png"):
        assert (out / name).is_file(), name
    md = (out / "summary.md").read_text()
    assert "## Failed jobs" in md and "- job 1 (agent.tau=5.0, seed 0" in md and "got 5.0" in md


def test_rerun_of_a_finished_sweep_trains_nothing(joblib_sweep) -> None:
    sweep_dir, _ = joblib_sweep
    finished = [sweep_dir / "0", sweep_dir / "2"]
    before = {p: (p / "checkpoints" / "latest.pt").stat().st_mtime_ns for p in finished}
    events = {p: sorted(p.glob("events.out.tfevents.*")) for p in finished}
    # the same sweep again: the two finished jobs are skipped, the two invalid ones fail again at validation
    # (n_jobs=1: joblib runs them in this process, sparing two worker start-ups that would only import torch)
    proc = run_sweep(
        sweep_dir, "seed=range(2)", "agent.tau=0.5,5.0", "hydra/launcher=joblib", "hydra.launcher.n_jobs=1"
    )
    assert proc.returncode != 0 and "agent.tau must be in (0, 1]" in proc.stderr
    assert proc.stdout.count("is finished; skipped") == 2
    assert "done:" not in proc.stdout  # training prints "done: N steps ..." at its end
    for p in finished:
        assert (p / "checkpoints" / "latest.pt").stat().st_mtime_ns == before[p]
        assert sorted(p.glob("events.out.tfevents.*")) == events[p]
        assert "skipped_at" in layout.read_status(p)


# ---- ddpg_uav.cli.sweep in-process ----------------------------------------------------------------------------


def _finish(run_dir: Path) -> None:
    (run_dir / "checkpoints").mkdir(parents=True)
    (run_dir / "checkpoints" / "latest.pt").write_bytes(b"x")
    (run_dir / "eval").mkdir()
    (run_dir / "eval" / "metrics.json").write_text("{}")


def test_config_digest_ignores_where_and_how_verbosely(compose_config) -> None:
    base = sweep.config_digest(compose_config("train.progress=true"))
    assert sweep.config_digest(compose_config("train.progress=false", "eval.outputs_root=/elsewhere")) == base
    assert sweep.config_digest(compose_config("eval.figures=false")) == base  # the same metrics, no pictures
    assert sweep.config_digest(compose_config("agent.tau=0.1")) != base


def test_run_job_records_success_and_skips_a_finished_run(compose_config, tmp_path: Path) -> None:
    cfg = compose_config("seed=3")
    calls: list[int] = []

    def task(c):
        calls.append(int(c.seed))
        _finish(tmp_path)
        return 0.5

    assert sweep.run_job(cfg, tmp_path, task) == 0.5
    assert layout.read_status(tmp_path)["status"] == "completed"
    assert sweep.run_job(cfg, tmp_path, task) is None  # finished: not called again
    assert calls == [3]


def test_run_job_refuses_a_dir_of_another_config(compose_config, tmp_path: Path) -> None:
    """A changed sweep renumbers its jobs: job N's dir may hold another config's run, finished or failed."""
    finished, failed = tmp_path / "a", tmp_path / "b"
    sweep.run_job(compose_config("seed=1"), finished, lambda c: _finish(finished))
    with pytest.raises(errors.SweepError, match="finished run of another config"):
        sweep.run_job(compose_config("seed=2"), finished, lambda c: None)
    with pytest.raises(ValueError):
        sweep.run_job(compose_config("agent.tau=5.0"), failed, lambda c: None)
    with pytest.raises(errors.SweepError, match="failed job of another config"):
        sweep.run_job(compose_config("agent.tau=0.5"), failed, lambda c: None)


def test_run_job_skips_a_finished_run_whose_config_only_lacks_keys_added_since(compose_config, tmp_path: Path) -> None:
    """A run finished before a key was added to the config took that key's default: its digest differs, but its
    saved config (latest.pt) equals today's wherever both have a key, the rule a resume applies, so it is the same
    run and skipped; a saved value that differs is still another config."""
    from ddpg_uav.config import to_plain
    from ddpg_uav.training.checkpoint import save_checkpoint

    cfg = compose_config("seed=4")
    older = to_plain(cfg)
    del older["train"]["num_seeds"]  # a key this run's code did not have yet
    for name, saved in (("older", older), ("other", {**older, "agent": {**older["agent"], "tau": 0.5}})):
        run_dir = tmp_path / name
        _finish(run_dir)
        save_checkpoint({"resume": {}, "config": saved}, run_dir / "checkpoints" / "latest.pt")
        layout.write_status(run_dir, overrides=["seed=4"], config_digest="digest-of-then", status="completed")
    assert sweep.run_job(cfg, tmp_path / "older", lambda c: pytest.fail("trained again")) is None
    assert layout.read_status(tmp_path / "older")["config_digest"] == sweep.config_digest(cfg)
    with pytest.raises(errors.SweepError, match="finished run of another config"):
        sweep.run_job(cfg, tmp_path / "other", lambda c: None)


def test_run_job_raises_config_errors_as_exceptions(compose_config, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="agent.tau"):
        sweep.run_job(compose_config("agent.tau=5.0"), tmp_path, lambda c: pytest.fail("trained"))
    status = layout.read_status(tmp_path)
    assert status["status"] == "failed" and "agent.tau" in status["error"] and "Traceback" in status["traceback"]


def test_run_job_turns_the_cli_exit_into_its_error(compose_config, tmp_path: Path) -> None:
    def task(c):
        try:
            raise FloatingPointError("non-finite critic_loss at step 40")
        except FloatingPointError:
            sys.exit(3)  # what the CLI does: one line on stderr, an exit status

    with pytest.raises(errors.JobFailed, match="non-finite critic_loss"):
        sweep.run_job(compose_config(), tmp_path, task)
    assert layout.read_status(tmp_path)["error"] == (
        "FloatingPointError: non-finite critic_loss at step 40 (training exited with status 3)"
    )

    def stopped(c):
        sys.exit(143)  # SIGTERM: latest.pt written, a rerun resumes

    with pytest.raises(errors.JobFailed):
        sweep.run_job(compose_config(), tmp_path, stopped)
    assert layout.read_status(tmp_path)["status"] == "interrupted"


def test_run_job_resumes_a_cut_off_run(compose_config, tmp_path: Path) -> None:
    cfg = compose_config()
    if "resume" not in cfg.train:
        pytest.skip("training has no train.resume")
    (tmp_path / "checkpoints").mkdir()
    (tmp_path / "checkpoints" / "latest.pt").write_bytes(b"x")
    seen: list[str] = []
    sweep.run_job(cfg, tmp_path, lambda c: seen.append(c.train.resume))
    assert seen == [str(tmp_path)] and layout.read_status(tmp_path)["resumed"] is True


# ---- a real Ray head on 127.0.0.1 -------------------------------------------------------------------------


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_for_port(port: int, proc: subprocess.Popen, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"ray start exited with {proc.returncode}")
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.5)
    raise TimeoutError(f"the Ray head did not open 127.0.0.1:{port} in {timeout} s")


def test_ray_cluster_sweep(tmp_path: Path) -> None:
    pytest.importorskip("ray", reason="the `cluster` extra is not installed")
    pytest.importorskip("hydra_plugins.hydra_ray_launcher", reason="the `cluster` extra is not installed")
    ray_bin = Path(sys.executable).with_name("ray")
    port, client_port = _free_port(), _free_port()
    temp_dir = tempfile.mkdtemp(prefix="ray", dir="/tmp")  # short: Ray's unix socket paths must fit 107 bytes
    env = {
        **os.environ,
        "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0",  # every Ray address on loopback, never the host's IP
        "RAY_AUTH_TOKEN": secrets.token_hex(16),  # Ray 2.x clusters require a token; driver and head share it
        "RAY_USAGE_STATS_ENABLED": "0",
        "RAY_ADDRESS": f"127.0.0.1:{port}",
    }
    head = subprocess.Popen(
        [
            str(ray_bin),
            "start",
            "--head",
            "--block",
            f"--port={port}",
            f"--ray-client-server-port={client_port}",
            "--num-cpus=2",
            "--include-dashboard=false",
            "--disable-usage-stats",
            f"--temp-dir={temp_dir}",
            "--object-store-memory=100000000",
        ],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    try:
        _wait_for_port(port, head, timeout=90)
        sweep_dir = tmp_path / "multirun"
        proc = run_sweep(sweep_dir, "seed=range(2)", "hydra/launcher=ray_cluster", env=env)
        assert proc.returncode == 0, proc.stderr[-3000:]
        for num in ("0", "1"):
            assert_complete(sweep_dir / num)
        rows = across_seeds.aggregate(sweep_dir)["rows"]
        assert [(r["group"], r["seeds"], r["failed"]) for r in rows] == [("all", 2, 0)]
    finally:
        # the head and every Ray process it started share its session (process group): stop them all
        for sig, wait in ((signal.SIGTERM, 10), (signal.SIGKILL, 5)):
            try:
                os.killpg(head.pid, sig)
            except ProcessLookupError:
                break
            deadline = time.monotonic() + wait
            while time.monotonic() < deadline:
                head.poll()  # reap the leader, so only live members keep the group
                try:
                    os.killpg(head.pid, 0)
                except ProcessLookupError:
                    break
                time.sleep(0.2)
        head.wait(timeout=10)
        shutil.rmtree(temp_dir, ignore_errors=True)


def test_status_file_is_json(tmp_path: Path) -> None:
    layout.write_status(tmp_path, status="running", note=Path("x"))
    assert json.loads((tmp_path / layout.STATUS_FILE).read_text()) == {"status": "running", "note": "x"}
    assert not list(tmp_path.glob(".*.tmp"))


def test_a_sweep_of_seeds_side_by_side_aggregates_its_members_and_reruns_nothing(tmp_path: Path) -> None:
    """``make sweep``'s default: one job per swept value, each job's seeds in one process (train.num_seeds); the
    aggregate counts every member as a seed of its job's group, and a rerun of the finished sweep trains nothing."""
    sweep_dir = tmp_path / "multirun"
    proc = run_sweep(sweep_dir, "seed=0", "train.num_seeds=2", "agent.tau=0.5,0.25")
    assert proc.returncode == 0, proc.stderr[-3000:]
    for num in ("0", "1"):
        assert (sweep_dir / num / "seed_group.json").is_file() and (sweep_dir / num / "members.md").is_file()
        for seed in (0, 1):
            member = sweep_dir / num / f"seed_{seed}"
            assert (member / "eval" / "metrics.json").is_file() and (member / "checkpoints" / "latest.pt").is_file()
        assert layout.is_finished(sweep_dir / num) and layout.read_status(sweep_dir / num)["status"] == "completed"
    result = across_seeds.aggregate(sweep_dir)
    rows = {r["group"]: r for r in result["rows"]}
    assert set(rows) == {"agent.tau=0.5", "agent.tau=0.25"}
    assert all(r["seeds"] == 2 and r["failed"] == 0 for r in rows.values())
    assert sorted((j.name, j.seed) for j in result["jobs"]) == [
        ("0/seed_0", 0),
        ("0/seed_1", 1),
        ("1/seed_0", 0),
        ("1/seed_1", 1),
    ]
    latest = sweep_dir / "0" / "seed_1" / "checkpoints" / "latest.pt"
    before = latest.stat().st_mtime_ns
    again = run_sweep(sweep_dir, "seed=0", "train.num_seeds=2", "agent.tau=0.5,0.25")
    assert again.returncode == 0, again.stderr[-3000:]
    assert "is finished; skipped" in again.stdout and latest.stat().st_mtime_ns == before


def test_the_sweep_command_line_takes_the_old_flat_keys(monkeypatch: pytest.MonkeyPatch) -> None:
    """A sweep over an old key (agent.n_steps=1,3) sweeps its new one; Hydra's flags and the rest pass as given."""
    seen: list[list[str]] = []
    monkeypatch.setattr(sweep, "_sweep_main", lambda: seen.append(list(sys.argv)))
    monkeypatch.setattr(sys, "argv", ["sweep", "-m", "agent.n_steps=1,3", "seed=range(2)", "agent.tau=0.1"])
    sweep.main()
    assert seen == [["sweep", "-m", "agent.extras.n_steps=1,3", "seed=range(2)", "agent.tau=0.1"]]


def test_config_digest_is_the_digest_of_the_flat_layout(compose_config) -> None:
    """A job dir of a sweep run before agent.extras recorded the digest of its config with the extras flat: the
    same config gives the same digest today, so a rerun of that sweep skips its finished jobs."""
    cfg = compose_config("agent.extras.n_steps=3", "agent.extras.smooth_temporal=0.1")
    plain = OmegaConf.to_container(cfg, resolve=True, enum_to_str=True)
    plain["agent"].update(plain["agent"].pop("extras"))
    assert "extras" not in plain["agent"] and plain["agent"]["n_steps"] == 3
    assert sweep.config_digest(cfg) == sweep.config_digest(OmegaConf.create(plain))
    assert sweep.config_digest(cfg) != sweep.config_digest(compose_config("agent.extras.n_steps=3"))
