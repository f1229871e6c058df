"""Where a training run's time goes: the seconds of each phase of the training loop (Table 1's T1.6-T1.12).

Why: a run's wall time alone does not say whether the updates, the env or the acting dominate it, and that
is what decides which setting or which machine makes it faster (docs/performance.md uses these figures to
bound what any speed-up could reach). The trainer times each phase of every loop step with
``time.perf_counter`` and nothing else: no host synchronisation, no effect on what the run computes. On CUDA
the update's kernels run asynchronously, so there the updates' seconds are those the host spent launching
them, and the wait for them lands in whichever phase next reads a result back (acting, or the periodic log).
"""

from __future__ import annotations

from typing import Any, Optional

__all__ = ["LOOP_PHASES", "LoopTimes", "loop_times_text"]

# (key in metrics.json, what the closing line calls it), in the loop's order.
LOOP_PHASES: tuple[tuple[str, str], ...] = (
    ("acting", "acting"),
    ("env_step", "env steps"),
    ("buffer_write", "buffer writes"),
    ("updates", "updates"),
    ("periodic", "periodic work (logs, validation, checkpoints)"),
)


class LoopTimes:
    """Seconds the training loop spent in each phase (:data:`LOOP_PHASES`), and how many gradient updates it ran,
    over the whole run: a checkpoint carries them (:meth:`state_dict`), so a resumed run goes on counting. One
    resumed from a checkpoint written before they existed counts from its resume, and says so (``since_step``)."""

    __slots__ = ("seconds", "updates", "since_step")

    def __init__(self) -> None:
        self.seconds = [0.0] * len(LOOP_PHASES)
        self.updates = 0
        self.since_step: Optional[int] = None  # None: since the run's first step

    def add_step(self, boundaries: tuple[float, ...]) -> None:
        """One loop step, given ``time.perf_counter()`` at the start of every phase and at the end of the last
        (``len(LOOP_PHASES) + 1`` readings)."""
        sec = self.seconds
        for i in range(len(sec)):
            sec[i] += boundaries[i + 1] - boundaries[i]

    def as_dict(self) -> dict[str, Any]:
        """``{phase: seconds, ..., "updates_count": n}`` (and ``"since_step"`` when not from the first step): what
        eval/metrics.json keeps as ``train_loop_time_s`` and a checkpoint as ``progress["loop_time_s"]``."""
        out: dict[str, Any] = {key: round(s, 6) for (key, _), s in zip(LOOP_PHASES, self.seconds)}
        out["updates_count"] = self.updates
        if self.since_step is not None:
            out["since_step"] = self.since_step
        return out

    state_dict = as_dict

    def load_state_dict(self, saved: Optional[dict[str, Any]], step: int) -> None:
        """Go on from a checkpoint's :meth:`state_dict`; ``None`` (a checkpoint without one, taken at ``step``):
        start from zero and count from there."""
        if saved is None:
            self.seconds, self.updates, self.since_step = [0.0] * len(LOOP_PHASES), 0, step
            return
        self.seconds = [float(saved[key]) for key, _ in LOOP_PHASES]
        self.updates = int(saved["updates_count"])
        self.since_step = None if saved.get("since_step") is None else int(saved["since_step"])


def loop_times_text(times: dict[str, Any]) -> str:
    """The closing line's account of a :meth:`LoopTimes.as_dict`: the phases by time spent, the largest first,
    the updates with their count and mean (the minibatch sampling included)."""
    n = int(times.get("updates_count", 0))
    parts = []
    for key, name in sorted(LOOP_PHASES, key=lambda kn: -float(times.get(kn[0], 0.0))):
        s = float(times.get(key, 0.0))
        if key == "updates" and n:
            parts.append(f"{name} {s:.1f} s ({n} updates, {1e3 * s / n:.2f} ms each, minibatch sampling included)")
        else:
            parts.append(f"{name} {s:.1f} s")
    since = times.get("since_step")
    span = "the training loop" if since is None else f"the training loop since its resume at step {since}"
    return f"time in {span}: " + ", ".join(parts)
