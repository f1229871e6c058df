"""Validation: the current policy flown from the run's validation starts (``seed +
eval.validation_seed_offset``, disjoint from the test starts), with each flight's time over its optimum."""

from __future__ import annotations

from typing import Any, Optional

import numpy as np

from ddpg_uav.config import Config
from ddpg_uav.evaluation.episodes import EpisodeResults, run_episodes, summarize
from ddpg_uav.evaluation.report import time_to_goal_ratio
from ddpg_uav.policies import Policy
from ddpg_uav.tasks import Task


class Validator:
    """Flies validation passes. The optimum of the starts is ``Task.min_time``'s, which solves a set of starts once
    a process (every pass flies the same starts). The 3-D tasks' optimum is the exact CasADi reference of each
    start, not a bound: solved at the first pass (0.3-0.8 s a start, progress on stdout) and kept in the run dir's
    ``reference_times.json``, which the test reports and a later ``make eval`` read too."""

    def __init__(self, cfg: Config, task: Task) -> None:
        self.cfg, self.task = cfg, task

    def fly(self, policy: Policy, episodes: int, record: int) -> tuple[EpisodeResults, dict[str, Any]]:
        seed = self.cfg.seed + self.cfg.eval.validation_seed_offset
        results = run_episodes(policy, self.task, episodes, seed, self.cfg.eval.num_envs, record)
        return results, summarize(results, self.time_ratio(results))

    def time_ratio(self, results: EpisodeResults) -> Optional[np.ndarray]:
        """Each validation flight's time over its start's optimum, the test report's formula (None without an
        optimum)."""
        return time_to_goal_ratio(self.task, results)
