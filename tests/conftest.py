"""Shared fixtures: Hydra composition of the repo's conf/ with the compose API."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import DictConfig

import ddpg_uav  # noqa: F401  (registers the envs)
from ddpg_uav.config import CONFIG_DIR, register_configs, renamed_overrides
from ddpg_uav.training.loop import torch_settings_restored


@pytest.fixture(autouse=True)
def _torch_settings_of_the_process() -> Iterator[None]:
    """Each test gets torch's thread count and subnormal flushing as the process had them: a Trainer built
    in-process sets both (as `train` does for its run), and under pytest-xdist the next test on that worker
    could be from any file (hypothesis refuses to run with subnormals flushed)."""
    with torch_settings_restored():
        yield


@pytest.fixture
def compose_config() -> Callable[..., DictConfig]:
    """compose_config("task=attitude", "agent.tau=0.1") -> the composed (untyped-checked) DictConfig.

    From the package defaults (``tuned=none``) unless the test names a ``tuned=`` option or asks for what a user
    composes (``package_defaults=False``: the per-task defaults of conf/tuned/ apply). The overrides take the
    commands' own rewrite first (old keys under their new names: ``renamed_overrides``), as a user's do."""
    register_configs()

    def _compose(*overrides: str, config_name: str = "config", package_defaults: bool = True) -> DictConfig:
        extra = []
        if package_defaults and config_name == "config" and not any(o.startswith("tuned=") for o in overrides):
            extra = ["tuned=none"]  # the mechanism tests start from the dataclass defaults, not conf/tuned/
        with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
            return compose(config_name=config_name, overrides=renamed_overrides([*extra, *overrides]))

    return _compose


def _group(item: pytest.Item) -> str:
    mark = item.get_closest_marker("xdist_group")
    return str(mark.args[0]) if mark is not None else item.path.stem


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Under `make test` (pytest-xdist, ``--dist loadgroup``) a file's tests run on one worker, so each
    module-scoped fixture (a trained run, a sweep) is built once; a test that names its own group keeps it.

    The groups holding `slow` tests (minutes of whole commands) come first, so that they start at once on
    separate workers and the short files fill in around them (`make test` passes ``--no-loadscope-reorder``:
    xdist would otherwise hand out the groups with the most tests first)."""
    for item in items:
        if item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(item.path.stem))
    slow = {_group(item) for item in items if item.get_closest_marker("slow") is not None}
    items.sort(key=lambda item: _group(item) not in slow)  # stable: each group keeps its order
