"""Shared fixtures: Hydra composition of the repo's conf/ with the compose API."""

from __future__ import annotations

from collections.abc import Callable

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import DictConfig

import ddpg_uav  # noqa: F401  (registers the envs)
from ddpg_uav.config import CONFIG_DIR, register_configs


@pytest.fixture
def compose_config() -> Callable[..., DictConfig]:
    """compose_config("task=attitude", "agent.tau=0.1") -> the composed (untyped-checked) DictConfig.

    From the package defaults (``tuned=none``) unless the test names a ``tuned=`` option or asks for what a user
    composes (``package_defaults=False``: the per-task defaults of conf/tuned/ apply)."""
    register_configs()

    def _compose(*overrides: str, config_name: str = "config", package_defaults: bool = True) -> DictConfig:
        extra = []
        if package_defaults and config_name == "config" and not any(o.startswith("tuned=") for o in overrides):
            extra = ["tuned=none"]  # the mechanism tests start from the dataclass defaults, not conf/tuned/
        with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
            return compose(config_name=config_name, overrides=[*extra, *overrides])

    return _compose


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Under `make test` (pytest-xdist, ``--dist loadgroup``) a file's tests run on one worker, so each
    module-scoped fixture (a trained run, a sweep) is built once; a test that names its own group keeps it."""
    for item in items:
        if item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(item.path.stem))
