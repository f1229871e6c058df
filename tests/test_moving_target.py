"""``python -m ddpg_uav.cli.moving_target``: the guidance laws' table on fixed starts, as JSON."""

from __future__ import annotations

import json
from pathlib import Path

from ddpg_uav.cli.moving_target import main


def test_the_command_writes_a_row_per_task_motion_and_law(tmp_path: Path) -> None:
    out = tmp_path / "baselines.json"
    figure = tmp_path / "worst.png"
    assert main(["--starts", "3", "--seed", "1", "--json", str(out), "--figure", str(figure)]) == 0
    assert figure.read_bytes().startswith(b"\x89PNG")
    data = json.loads(out.read_text())
    assert data["starts"] == 3 and len(data["rows"]) == 4 * 4 + 4 * 5
    straight = [r for r in data["rows"] if r["motion"] == "straight"]
    assert all("ratio_median" in r for r in straight)
    assert all(r["ratio_max_start"] in range(3) for r in straight if r["ratio_max"] is not None)
    assert all("ratio_median" not in r for r in data["rows"] if r["motion"] in ("weave", "evade"))
