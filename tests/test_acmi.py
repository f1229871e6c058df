"""Tacview replays (ddpg_uav/evaluation/acmi.py): the files follow the ACMI 2.2 text format line by line, and their
positions, turned back into local metres, are the episode's trajectory to 0.1 m."""

from __future__ import annotations

import math
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ddpg_uav.config import AttitudeTaskConfig, PositionTaskConfig, validate
from ddpg_uav.evaluation.acmi import ORIGIN, GeoOrigin, acmi_text, geo_to_local, local_to_geo
from ddpg_uav.evaluation.episodes import run_episodes
from ddpg_uav.policies import load_policy
from ddpg_uav.tasks import Task
from ddpg_uav.training.loop import train

NUMBER = r"-?\d+(\.\d+)?"
OBJECT_LINE = re.compile(r"^(?P<id>[0-9a-f]+),T=(?P<t>[^,]*)(?P<props>(,[A-Za-z]+=[^,]*)*)$")


def parse_acmi(text: str) -> dict:
    """A strict reader of the subset we write: the two header lines, global (object 0) properties, frames
    ``#<seconds>`` and object lines ``<hex id>,T=<fields>[,Key=Value...]``; anything else fails."""
    lines = text.splitlines()
    assert lines[:2] == ["FileType=text/acmi/tacview", "FileVersion=2.2"]
    header: dict[str, str] = {}
    frames: list[tuple[float, dict[str, list[float]]]] = []
    props: dict[str, dict[str, str]] = {}
    for line in lines[2:]:
        if line.startswith("0,"):
            assert not frames, f"global property after the first frame: {line}"
            for item in line[2:].split(","):
                key, value = item.split("=", 1)
                header[key] = value
        elif line.startswith("#"):
            assert re.fullmatch(NUMBER, line[1:]), line
            frames.append((float(line[1:]), {}))
        else:
            m = OBJECT_LINE.match(line)
            assert m and frames, f"not an ACMI object line inside a frame: {line!r}"
            fields = m["t"].split("|")
            assert len(fields) in (3, 6) and all(re.fullmatch(NUMBER, f) for f in fields), line
            frames[-1][1][m["id"]] = [float(f) for f in fields]
            for item in filter(None, m["props"].split(",")):
                key, value = item.split("=", 1)
                props.setdefault(m["id"], {})[key] = value
    return {"header": header, "frames": frames, "props": props}


@pytest.fixture(scope="module")
def position_episode():
    task = Task.from_config(PositionTaskConfig())
    results = run_episodes(load_policy("position"), task, 2, seed=5, num_envs=2, record=1)
    return task, results.trajectories[0]


def test_geo_offsets_round_trip_and_match_the_wgs84_radii() -> None:
    north, east = np.array([0.0, 10_000.0, -3_000.0]), np.array([0.0, 5_000.0, 12_000.0])
    back = geo_to_local(*local_to_geo(north, east))
    np.testing.assert_allclose(back, (north, east), atol=1e-9)
    # one degree of latitude at 40.4 N is 111.04 km on WGS-84; one of longitude 84.86 km
    m, n = ORIGIN.radii()
    assert math.radians(1) * m == pytest.approx(111_040, abs=30)
    assert math.radians(1) * n * math.cos(math.radians(40.4)) == pytest.approx(84_860, abs=40)
    assert GeoOrigin(0.0, 0.0).radii()[1] == pytest.approx(6_378_137.0)


def test_a_position_replay_parses_and_gives_back_the_trajectory(position_episode) -> None:
    task, trajectory = position_episode
    text = acmi_text(trajectory, "position", task.params.na_max, "test", ring_radius=task.params.d_min)
    acmi = parse_acmi(text)
    assert float(acmi["header"]["ReferenceLatitude"]) == ORIGIN.latitude
    assert float(acmi["header"]["ReferenceLongitude"]) == ORIGIN.longitude
    times = [t for t, _ in acmi["frames"]]
    assert len(times) == len(trajectory.states)
    np.testing.assert_allclose(np.diff(times), task.params.dt, atol=1e-9)
    track = np.array([objects["1"] for _, objects in acmi["frames"]])
    north, east = geo_to_local(track[:, 1], track[:, 0])
    s = trajectory.states
    assert np.abs(north - s[:, 3]).max() <= 0.1 and np.abs(east - s[:, 5]).max() <= 0.1
    np.testing.assert_allclose(track[:, 2], s[:, 4], atol=0.1)
    # Tacview's yaw is the heading clockwise from north: psi_c is counter-clockwise
    heading_error = (track[:, 5] + np.degrees(s[:, 2]) + 180.0) % 360.0 - 180.0
    assert np.abs(heading_error).max() <= 1e-6
    # bank of the coordinated turn: atan(N_a), N_a > 0 a right turn, right wing down
    na = np.clip(trajectory.actions.reshape(-1), -1, 1) * task.params.na_max
    np.testing.assert_allclose(track[:-1, 3], np.degrees(np.arctan(na)), atol=1e-6)
    target = acmi["frames"][0][1]["2"]
    t_north, t_east = geo_to_local(np.array([target[1]]), np.array([target[0]]))
    assert abs(t_north[0] - trajectory.target[0]) <= 0.1 and abs(t_east[0] - trajectory.target[1]) <= 0.1
    assert acmi["props"]["2"]["Radius"] == f"{task.params.d_min:g}"
    assert acmi["props"]["1"]["Type"] == "Air+FixedWing"


def test_an_attitude_replay_marks_the_target_heading() -> None:
    task = Task.from_config(AttitudeTaskConfig())
    trajectory = run_episodes(load_policy("attitude"), task, 1, seed=2, num_envs=1, record=1).trajectories[0]
    acmi = parse_acmi(acmi_text(trajectory, "attitude", task.params.na_max, "test"))
    start = acmi["frames"][0][1]
    marker_n, marker_e = geo_to_local(np.array([start["2"][1]]), np.array([start["2"][0]]))
    bearing = math.atan2(-(marker_e[0] - trajectory.states[0, 5]), marker_n[0] - trajectory.states[0, 3])
    assert abs((bearing - float(trajectory.target) + math.pi) % (2 * math.pi) - math.pi) <= 1e-6
    assert acmi["props"]["2"]["Name"].startswith("Target heading")


def _evaluate(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    cmd = [sys.executable, "-m", "ddpg_uav.cli.evaluate", *args]
    return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=300)


def test_make_eval_writes_one_replay_per_recorded_episode(tmp_path: Path) -> None:
    out = tmp_path / "report"
    args = ("eval.acmi=true", "eval.episodes=6", "eval.num_envs=6", "eval.figure_episodes=3", f"eval.out_dir={out}")
    result = _evaluate("task=position", *args, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    replays = sorted((out / "acmi").iterdir())
    assert [p.name for p in replays] == ["episode_0.acmi", "episode_1.acmi", "episode_2.acmi"]
    for path in replays:
        assert f"wrote {path}" in result.stdout
        acmi = parse_acmi(path.read_text())
        assert "shipped policy position.pt: position episode" in acmi["header"]["Title"]


def test_a_replay_of_a_generic_env_is_refused_in_one_line(tmp_path: Path, compose_config: Any) -> None:
    tiny = ("train.total_steps=64", "train.progress=false", "agent.batch_size=16", "agent.hidden_sizes=[8,8]")
    budget = ("eval.episodes=1", "eval.num_envs=1", "train.eval_every=1000", "train.eval_episodes=1")
    train(validate(compose_config("task=gym", *tiny, *budget)), tmp_path / "run")
    result = _evaluate("eval.acmi=true", f"eval.run={tmp_path / 'run'}", cwd=tmp_path)
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1
    assert "eval.acmi=true needs a UAV task" in result.stderr


def test_an_endpoint_replay_marks_the_target_point_its_ring_and_entry_heading(tmp_path: Path) -> None:
    from ddpg_uav.config import EndpointTaskConfig
    from ddpg_uav.evaluation.acmi import write_acmi_files
    from ddpg_uav.reference.baselines import make_baseline

    task = Task.from_config(EndpointTaskConfig())
    pursuit = make_baseline("pure_pursuit", "endpoint", task.params)
    trajectory = run_episodes(pursuit, task, 1, seed=4, num_envs=1, record=1).trajectories[0]
    (path,) = write_acmi_files(tmp_path, [trajectory], "endpoint", task.params, "test")
    acmi = parse_acmi(path.read_text())
    start = acmi["frames"][0][1]
    north, east = geo_to_local(np.array([start["2"][1]]), np.array([start["2"][0]]))
    np.testing.assert_allclose([north[0], east[0]], trajectory.target[:2], atol=1e-3)  # the point, not a heading
    assert acmi["props"]["2"]["Radius"] == "500"
    heading = math.degrees(-float(trajectory.target[2])) % 360.0
    assert acmi["props"]["2"]["Name"] == f"Target entry heading {heading:.0f} deg"


@pytest.mark.parametrize("motion", ["turn", "evade"])
def test_a_moving_target_replay_flies_the_target_as_the_env_did(tmp_path: Path, motion: str) -> None:
    from ddpg_uav.config import InterceptTaskConfig
    from ddpg_uav.evaluation.acmi import write_acmi_files
    from ddpg_uav.reference.guidance import make_guidance_law
    from ddpg_uav.sim.target_motion import RATE, SPEED

    task = Task.from_config(InterceptTaskConfig(target_motion=motion))
    law = make_guidance_law("pure_pursuit", "intercept", task.params)
    env = task.make_vector_env(1)
    obs, info = env.reset(seed=6)
    flown = [info["target_state"][0].copy()]  # (v_T, 0, psi_T, x, y, z) at each decision, as the env flew it
    for _ in range(60):
        obs, _, _, _, info = env.step(law(obs))
        flown.append(info["target_state"][0].copy())
    trajectory = run_episodes(law, task, 1, seed=6, num_envs=1, record=1).trajectories[0]
    (path,) = write_acmi_files(tmp_path, [trajectory], "intercept", task.params, "test")
    acmi = parse_acmi(path.read_text())
    assert all("2" in objects for _, objects in acmi["frames"])  # the target in every frame
    track = np.array([objects["2"] for _, objects in acmi["frames"]])
    north, east = geo_to_local(track[:, 1], track[:, 0])
    n = min(len(flown), len(track))  # the episode may end (and the env start another) before 60 decisions
    assert n > 20
    flown = np.array(flown[:n])
    assert np.abs(north[:n] - flown[:, 3]).max() <= 0.1 and np.abs(east[:n] - flown[:, 5]).max() <= 0.1
    np.testing.assert_allclose(track[:, 2], trajectory.states[:, 4], atol=0.1)  # level, at our height
    heading_error = (track[:n, 5] + np.degrees(flown[:, 2]) + 180.0) % 360.0 - 180.0
    assert np.abs(heading_error).max() <= 1e-6
    assert acmi["props"]["2"]["Type"] == "Air+FixedWing" and acmi["props"]["2"]["Radius"] == "500"
    if motion == "turn":  # a constant rate: a constant bank, atan(-v_T rate / g)
        row = trajectory.target
        expected = math.degrees(math.atan(-row[SPEED] * row[RATE] / task.params.g))
        np.testing.assert_allclose(track[:, 3], expected, atol=1e-5)
