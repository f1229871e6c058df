"""When a run stops, which validation pass becomes best.pt, and when an attempt starts over: the rules of
``train.stop_at_success``, ``stop_after_passes``, ``stop_at_time_ratio``, ``max_command_rate``,
``prefer_shorter_flights``, ``tie_scores_from`` and ``restart_below``, as pure functions of the config, the loop
state and a pass's summary."""

from __future__ import annotations

from typing import Any, Optional

from ddpg_uav.config import TrainConfig
from ddpg_uav.training.state import LoopState

# What a validation pass must meet to stop the run, as metrics.json and the closing lines name them.
STOP_RULE_KEYS = ("stop_at_success", "stop_after_passes", "stop_at_time_ratio", "max_command_rate")


def at_most(value: Optional[float], limit: float) -> bool:
    """A measured figure within its limit; a figure that was not measured (None) is not."""
    return value is not None and value <= limit


def counts_toward_stop(
    tc: TrainConfig, score: float, time_ratio: Optional[float], command_rate: Optional[float]
) -> bool:
    """Whether a validation pass counts toward ``train.stop_at_success``: it scores that, its flights take at
    most ``train.stop_at_time_ratio`` times the optimum (when set) and its command is no busier than
    ``train.max_command_rate`` (when set). A pass without the figure a limit needs does not count."""
    if tc.stop_at_success is None or score < tc.stop_at_success:
        return False
    return within_stop_limits(tc, time_ratio, command_rate)


def within_stop_limits(tc: TrainConfig, time_ratio: Optional[float], command_rate: Optional[float]) -> bool:
    """Whether a validation pass meets the stop rule's limits other than its score: flights within
    ``train.stop_at_time_ratio`` times the optimum and a command no busier than ``train.max_command_rate``,
    each when set (and always when neither is)."""
    if tc.stop_at_time_ratio is not None and not at_most(time_ratio, tc.stop_at_time_ratio):
        return False
    return tc.max_command_rate is None or at_most(command_rate, tc.max_command_rate)


def restart_due(tc: TrainConfig, s: LoopState) -> bool:
    """Whether the current attempt starts over (``train.restart_below``): restarts are left, it has trained
    ``train.restart_after`` transitions, and its best validation score is below ``train.restart_below``, counting
    only the passes within the stop rule's limits (:func:`within_stop_limits`): with ``restart_below`` equal to
    ``train.stop_at_success``, an attempt that has not met the stop rule in time starts over."""
    return (
        tc.restart_below is not None
        and s.attempt < tc.max_restarts
        and s.step - s.attempt_start >= tc.restart_after
        and (s.attempt_best_score is None or s.attempt_best_score < tc.restart_below)
    )


def reached_stop_score(tc: TrainConfig, best_score: Optional[float], passes_at_stop_score: int = 0) -> bool:
    """Whether ``train.stop_after_passes`` consecutive validation passes counted toward the stop
    (:func:`counts_toward_stop`; the run then stops training); with one pass and no time or command limit, whether
    any pass has scored ``train.stop_at_success``."""
    if tc.stop_at_success is None or best_score is None:
        return False
    if tc.stop_after_passes == 1 and tc.stop_at_time_ratio is None and tc.max_command_rate is None:
        return best_score >= tc.stop_at_success
    return passes_at_stop_score >= tc.stop_after_passes


def command_rate_of(summary: dict[str, Any]) -> Optional[float]:
    """A validation pass's command rate, what ``train.max_command_rate`` limits: the mean abs(dN_a/dt) [1/s], and for
    the 3-D tasks the busier of it and the vertical command's mean abs(dN_v/dt); None where none was measured."""
    rates = [summary.get(key) for key in ("command_rate_mean", "vertical_command_rate_mean")]
    measured = [rate for rate in rates if rate is not None]
    return max(measured) if measured else None


def score_of(summary: dict[str, Any]) -> float:
    """A validation's score: its success rate, or the mean return of a task without success (task=gym)."""
    return float(summary.get("success_rate", summary["mean_return"]))


def replaces_best(
    score: float,
    time_ratio: Optional[float],
    best_score: Optional[float],
    best_time_ratio: Optional[float],
    prefer_shorter_flights: bool,
    command_rate: Optional[float] = None,
    best_command_rate: Optional[float] = None,
    max_command_rate: Optional[float] = None,
    tie_scores_from: Optional[float] = None,
) -> bool:
    """Whether a validation pass replaces best.pt: a higher score always; an equal one if it is the later pass
    (trained longer: validation success often ties at 1.0 while the flights still get shorter), or with
    ``prefer_shorter_flights`` only if its flights are no longer than best.pt's (a mean time ratio of None, no
    successful flight or no optimum, never beats a number). With ``max_command_rate``, of two passes tied on the
    score one whose command rate is at most that limit (calm) comes before a busier one, before the flights are
    compared; a rate of None is not calm. With ``tie_scores_from``, scores at or above it compare as equal (each
    counts as ``tie_scores_from``): the passes good enough are then told apart by the command and the flights."""
    if best_score is not None and tie_scores_from is not None:
        score, best_score = min(score, tie_scores_from), min(best_score, tie_scores_from)
    if best_score is None or score > best_score:
        return True
    if score < best_score:
        return False
    if max_command_rate is not None:
        calm = at_most(command_rate, max_command_rate)
        best_calm = at_most(best_command_rate, max_command_rate)
        if calm != best_calm:
            return calm
    if not prefer_shorter_flights or best_time_ratio is None:
        return True
    return at_most(time_ratio, best_time_ratio)


def take_if_best(tc: TrainConfig, s: LoopState, summary: dict[str, Any]) -> bool:
    """Whether the pass of ``summary`` replaces best.pt (:func:`replaces_best`); if it does, the loop state
    records its score, time ratio and command rate as best.pt's."""
    score, ratio, rate = score_of(summary), summary.get("time_ratio_mean"), command_rate_of(summary)
    if not replaces_best(
        score,
        ratio,
        s.best_score,
        s.best_time_ratio,
        tc.prefer_shorter_flights,
        rate,
        s.best_command_rate,
        tc.max_command_rate,
        tc.tie_scores_from,
    ):
        return False
    s.best_score, s.best_time_ratio, s.best_command_rate = score, ratio, rate
    return True


def count_toward_stop(tc: TrainConfig, s: LoopState, summary: dict[str, Any]) -> None:
    """The run of consecutive passes that counted toward the stop (:func:`counts_toward_stop`), ended or
    lengthened by the pass of ``summary``."""
    at_stop = counts_toward_stop(tc, score_of(summary), summary.get("time_ratio_mean"), command_rate_of(summary))
    s.passes_at_stop_score = s.passes_at_stop_score + 1 if at_stop else 0


def note_attempt_score(tc: TrainConfig, s: LoopState, summary: dict[str, Any]) -> None:
    """The current attempt's best score, counting a pass only within the stop rule's limits (what
    :func:`restart_due` compares with ``train.restart_below``)."""
    if within_stop_limits(tc, summary.get("time_ratio_mean"), command_rate_of(summary)):
        score = score_of(summary)
        s.attempt_best_score = score if s.attempt_best_score is None else max(s.attempt_best_score, score)
