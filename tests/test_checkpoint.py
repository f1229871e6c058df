"""Checkpoints: atomic writes, safe loads, format tags."""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from ddpg_uav.training.checkpoint import (
    CheckpointError,
    check_compatible,
    checkpoint_shape,
    load_checkpoint,
    save_checkpoint,
    task_shape,
)


def test_round_trip(tmp_path: Path) -> None:
    payload = {"weights": torch.arange(5.0), "progress": {"step": 3, "name": "x", "values": [1.0, float("inf")]}}
    path = save_checkpoint(payload, tmp_path / "a" / "ckpt.pt")
    loaded = load_checkpoint(path)
    assert torch.equal(loaded["weights"], payload["weights"])
    assert loaded["progress"] == payload["progress"]
    assert list(path.parent.iterdir()) == [path]  # no temporary file left behind


class _WritesMarker:
    """Unpickling this object would create a marker file: proof that a load ran code."""

    def __init__(self, marker: str) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (Path(self.marker),))


def test_file_carrying_code_is_refused_and_nothing_runs(tmp_path: Path) -> None:
    marker = tmp_path / "code_ran"
    path = tmp_path / "evil.pt"
    torch.save({"kind": "ddpg-uav-checkpoint", "format_version": 1, "x": _WritesMarker(str(marker))}, path)
    with pytest.raises(CheckpointError, match="refused"):
        load_checkpoint(path)
    assert not marker.exists()
    # the same file does run code under a plain pickle load: the test's file really is dangerous
    with path.open("rb") as handle:
        torch.load(handle, weights_only=False)
    assert marker.exists()


def test_foreign_or_versioned_files_are_refused(tmp_path: Path) -> None:
    torch.save({"something": 1}, tmp_path / "other.pt")
    with pytest.raises(CheckpointError, match="not a ddpg-uav checkpoint"):
        load_checkpoint(tmp_path / "other.pt")
    torch.save({"kind": "ddpg-uav-checkpoint", "format_version": 999}, tmp_path / "future.pt")
    with pytest.raises(CheckpointError, match="format version 999"):
        load_checkpoint(tmp_path / "future.pt")
    with pytest.raises(CheckpointError, match="does not exist"):
        load_checkpoint(tmp_path / "missing.pt")


def test_truncated_file_is_refused(tmp_path: Path) -> None:
    path = save_checkpoint({"w": torch.zeros(1000)}, tmp_path / "c.pt")
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError):
        load_checkpoint(path)


def test_failed_write_keeps_previous_checkpoint(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = save_checkpoint({"w": torch.ones(3)}, tmp_path / "latest.pt")

    def failing_save(obj, handle, *args, **kwargs):
        handle.write(b"partial")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(torch, "save", failing_save)
    with pytest.raises(OSError):
        save_checkpoint({"w": torch.zeros(3)}, path)
    monkeypatch.undo()
    assert torch.equal(load_checkpoint(path)["w"], torch.ones(3))
    assert sorted(os.listdir(tmp_path)) == ["latest.pt"]


def test_pickle_error_type_is_what_torch_raises(tmp_path: Path) -> None:
    # guards the except clause in load_checkpoint against a change in torch's refusal type
    path = tmp_path / "evil.pt"
    torch.save({"x": _WritesMarker(str(tmp_path / "m"))}, path)
    with pytest.raises(pickle.UnpicklingError):
        torch.load(path, weights_only=True)


def test_check_compatible_names_both_shapes() -> None:
    data = {"shape": task_shape("position", 3, 1, [64, 64])}
    check_compatible(data, 3, 1, [64, 64], "position")
    check_compatible(data, 3, 1, (64, 64))  # task=None: tensor shapes only
    cases = [
        ((3, 1, [32, 32], "position"), "hidden [32, 32]"),
        ((1, 1, [64, 64], "attitude"), "task attitude, obs 1"),
        ((3, 2, [64, 64], "position"), "action 2"),
    ]
    for (obs_dim, action_dim, hidden, task), wanted in cases:
        with pytest.raises(CheckpointError) as info:
            check_compatible(data, obs_dim, action_dim, hidden, task, source="x.pt")
        message = str(info.value)
        assert message.startswith("x.pt holds (task position, obs 3, action 1, hidden [64, 64]), which does not fit (")
        assert wanted in message and "\n" not in message


def test_shape_of_a_file_without_shape_section_comes_from_its_policy() -> None:
    data = {
        "policy": {
            "task": {"name": "attitude"},
            "obs_dim": 1,
            "action_dim": 1,
            "agent_config": {"hidden_sizes": [16, 16]},
        }
    }
    assert checkpoint_shape(data) == task_shape("attitude", 1, 1, [16, 16])
    with pytest.raises(CheckpointError, match=r"which does not fit \(task position"):
        check_compatible(data, 1, 1, [16, 16], "position")


def _shipped_with(tmp_path: Path, name: str, edit) -> Path:
    """The shipped position policy, edited by ``edit(data)`` and saved (format tags kept) as ``tmp_path/name``."""
    from ddpg_uav.policies import resolve_checkpoint

    data = load_checkpoint(resolve_checkpoint("position"))
    edit(data)
    payload = {k: v for k, v in data.items() if k not in ("kind", "format_version")}
    return save_checkpoint(payload, tmp_path / name)


@pytest.mark.parametrize("value", [float("nan"), float("inf")])
def test_non_finite_weights_are_refused_at_every_load_naming_the_tensor(tmp_path: Path, value: float) -> None:
    from ddpg_uav.policies import load_policy

    def poison(data: dict) -> None:
        key = next(iter(data["policy"]["actor"]))
        data["policy"]["actor"][key].view(-1)[0] = value

    path = _shipped_with(tmp_path, "bad.pt", poison)
    for load in (load_checkpoint, load_policy):
        with pytest.raises(CheckpointError) as info:
            load(path)
        message = str(info.value)
        assert "policy.actor." in message and "1 non-finite values" in message and "\n" not in message
    with pytest.raises(CheckpointError, match=r"agent\.critic\..* non-finite"):
        load_checkpoint(save_checkpoint({"agent": {"critic": {"w": torch.tensor([1.0, value])}}}, tmp_path / "c.pt"))


@pytest.mark.parametrize("command", ["export", "evaluate"])
def test_the_commands_refuse_a_checkpoint_with_nan_weights_in_one_line(tmp_path: Path, command: str) -> None:
    def poison(data: dict) -> None:
        next(iter(data["policy"]["actor"].values())).fill_(float("nan"))

    path = _shipped_with(tmp_path, "nan.pt", poison)
    key = "export" if command == "export" else "eval"
    out = tmp_path / "out"
    extra = ["eval.episodes=2"] if command == "evaluate" else []
    proc = subprocess.run(
        [sys.executable, "-m", f"ddpg_uav.cli.{command}", f"{key}.run={path}", f"{key}.out_dir={out}", *extra],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
    )
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "non-finite" in lines[0] and "policy.actor." in lines[0], proc.stderr
    assert not out.exists()


def _lie_about_obs_dim(data: dict) -> None:
    data["policy"]["obs_dim"] = data["shape"]["obs_dim"] = 9
    data["policy"]["actor_mirror"] = None  # else the mirror's signs are what give the lie away


POLICY_EDITS = {
    "missing key": (lambda d: d["policy"].pop("agent_config"), "has no 'agent_config' entry"),
    "lying obs_dim": (_lie_about_obs_dim, "actor weights do not fit the network it describes: "),
    "short scaler": (
        lambda d: d["policy"]["observation_scaler"].__setitem__("offset", [0.0]),
        "policy observation_scaler offset has shape (1,), not (",
    ),
    "wrong action bounds": (lambda d: d["policy"].__setitem__("action_low", [-1.0, -1.0]), "action_low has shape (2,)"),
}


@pytest.mark.parametrize("case", list(POLICY_EDITS))
def test_a_hand_edited_policy_is_refused_in_one_line(tmp_path: Path, case: str) -> None:
    from ddpg_uav.policies import load_policy

    edit, needle = POLICY_EDITS[case]
    path = _shipped_with(tmp_path, "edited.pt", edit)
    with pytest.raises(CheckpointError) as info:
        load_policy(path)
    assert needle in str(info.value) and "\n" not in str(info.value), str(info.value)


def test_an_empty_file_or_random_bytes_are_no_checkpoint(tmp_path: Path) -> None:
    (tmp_path / "empty.pt").write_bytes(b"")
    with pytest.raises(CheckpointError, match=r"empty \(0 bytes\): not a checkpoint"):
        load_checkpoint(tmp_path / "empty.pt")
    (tmp_path / "noise.pt").write_bytes(np.random.default_rng(0).bytes(4096))
    with pytest.raises(CheckpointError, match="is not a ddpg-uav checkpoint") as info:
        load_checkpoint(tmp_path / "noise.pt")
    assert "more than tensors" not in str(info.value)
    (tmp_path / "short.pt").write_bytes(b"PK\x03\x04" + b"\0" * 10)
    with pytest.raises(CheckpointError, match="cannot be read: .+") as info:
        load_checkpoint(tmp_path / "short.pt")
    assert "\n" not in str(info.value)


def test_a_write_torch_reports_as_a_runtime_error_is_an_os_error_and_keeps_the_old_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from ddpg_uav.errors import RunDirError

    path = save_checkpoint({"w": torch.ones(3)}, tmp_path / "latest.pt")

    def full_disk(obj, handle, *args, **kwargs):
        handle.write(b"PK partial")
        raise RuntimeError("[enforce fail at inline_container.cc:664] . unexpected pos 64 vs 10\nmore detail")

    monkeypatch.setattr(torch, "save", full_disk)
    with pytest.raises(RunDirError) as info:
        save_checkpoint({"w": torch.zeros(3)}, path)
    monkeypatch.undo()
    assert info.value.strerror.startswith("torch.save failed: [enforce fail") and "\n" not in info.value.strerror
    assert torch.equal(load_checkpoint(path)["w"], torch.ones(3))
    assert sorted(os.listdir(tmp_path)) == ["latest.pt"]


@pytest.mark.parametrize("command", ["export", "evaluate"])
def test_the_commands_refuse_an_unwritable_output_dir_in_one_line_before_the_work(tmp_path: Path, command: str) -> None:
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    key = "export" if command == "export" else "eval"
    proc = subprocess.run(
        [sys.executable, "-m", f"ddpg_uav.cli.{command}", f"{key}.run=attitude", f"{key}.out_dir={blocker / 'out'}"],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
    )
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 4 and len(lines) == 1 and "cannot write" in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr and "episodes" not in proc.stdout
