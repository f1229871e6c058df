"""The DDPG training loop of the paper's Table 1 as one object: :class:`Trainer`, and :func:`train` that runs it.

:meth:`Trainer.run` reads as Table 1; each of its lines is one method (``select_action``, ``env_step``, ``store``,
``learn``), the bookkeeping around them is three more (``log``, ``validate``, ``save``), and every variable
the loop carries lives in one :class:`LoopState`. Every stateful part saves itself (``state_dict()`` /
``load_state_dict()``: agent, replay buffer, noise, envs, loop state), and a checkpoint is
:meth:`Trainer.state_dict`; :meth:`Trainer.from_checkpoint` continues a run from its ``latest.pt``.

Reliability:

* ``checkpoints/latest.pt`` (every ``train.checkpoint_every`` transitions, on SIGINT/SIGTERM, at the end)
  holds everything the loop needs to continue exactly: networks, targets, optimizers, the replay buffer
  (``train.save_buffer``), the noise process and every generator state, the envs' full state, the current
  observations, counters, accumulators and rolling metrics. ``train.resume=<run dir>`` continues that run
  in place and ends with the same weights, bit for bit on CPU, as a run that was never stopped.
* SIGINT / SIGTERM: the loop finishes its vector step, writes latest.pt and raises
  :class:`~ddpg_uav.errors.TrainingInterrupted`. A second signal stops at once (the previous latest.pt stays
  intact: writes are atomic).
* A non-finite action, loss or Q value stops training with :class:`~ddpg_uav.errors.NumericalFault` naming the
  step and the quantity; a checkpoint is never written from non-finite weights, so latest.pt stays the last
  good one.
* A run dir that cannot be written, or a checkpoint write that fails (disk full), is a one-line
  :class:`~ddpg_uav.errors.RunDirError`.
"""

from __future__ import annotations

import contextlib
import functools
import signal
import sys
import time
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, Optional

import numpy as np
import torch

from ddpg_uav.config import Config, check_env_id
from ddpg_uav.errors import NumericalFault, ResumeNotExactWarning, TrainingInterrupted
from ddpg_uav.evaluation.episodes import EpisodeResults
from ddpg_uav.tasks import mirrored_transitions
from ddpg_uav.training.checkpoint import restoring_from
from ddpg_uav.training.end_of_run import finished_summary, run_facts, test_reports
from ddpg_uav.training.layout import FINAL_CHECKPOINT, prepare_run_dir
from ddpg_uav.training.outputs import RunOutputs, StopSignals
from ddpg_uav.training.resume import load_resume_checkpoint
from ddpg_uav.training.run import TrainingRun, first_non_finite, resume_hint
from ddpg_uav.training.state import SeedStreams, TrainSummary, Transition, true_next_observations
from ddpg_uav.training.stop_rules import (
    count_toward_stop,
    note_attempt_score,
    reached_stop_score,
    restart_due,
    take_if_best,
)
from ddpg_uav.training.validation import Validator


class Trainer(TrainingRun):
    """DDPG on one task, Table 1 of the paper, over the parts that :class:`~ddpg_uav.training.run.TrainingRun`
    builds from the ``make_*`` factories (:mod:`~ddpg_uav.training.factories`) and saves and restores.

    T1.1  Initialize the experience replay buffer D                     -> ``buffer``
    T1.2  Initialize mu, mu', Q, Q'                                    -> ``agent`` (targets start as copies)
    T1.3  For episode = 1 to M                                         -> ``train.max_episodes`` (and/or
                                                                          ``train.total_steps``); N envs run
                                                                          their episodes side by side
    T1.4    Initialize the OU process N(t), get the initial state s_0  -> ``noise.reset(mask)`` per env whose
                                                                          episode starts; same-step autoreset
    T1.5    For t = 1 to T                                             -> the env truncates at T decisions
    T1.6      a_t = mu(s_t) + N(t)                                     -> :meth:`select_action`, eq. (24)
    T1.7-8    Execute a_t, get r_t and s_{t+1}                         -> :meth:`env_step`
    T1.9      Save (s_t, a_t, r_t, s_{t+1}) into D                     -> :meth:`store` (plus ``terminated``)
    T1.10     Randomly sample a batch from D                           -> :meth:`learn`: ``buffer.sample_many``
    T1.11     Update theta^Q by eq. (18), theta^mu by eq. (21)         -> :meth:`learn`: ``agent.update``
    T1.12     Update theta^Q', theta^mu' by eq. (23)                   -> inside ``agent.update``

    With ``num_envs=1``, ``learning_starts=0`` and ``updates_per_step=None`` this is Table 1 as printed:
    one transition, then one sampled update. With N envs, each vector step stores N transitions and, by
    default, makes N updates, keeping one update per stored transition.
    """

    outputs: RunOutputs  # TensorBoard, figures and progress: open while run() runs

    def __init__(self, cfg: Config, run_dir: Path, started: Optional[float] = None) -> None:
        super().__init__(cfg, run_dir, started)
        self.intervals = {"log": self.tc.log_every, "eval": self.tc.eval_every, "checkpoint": self.tc.checkpoint_every}
        self.stop = StopSignals()
        self.validator = Validator(cfg, self.task)
        # (step, summary) of the newest periodic validation: finish() reuses it when no update came after it
        self._last_validation: Optional[tuple[int, dict[str, Any]]] = None

    # ---- Table 1 ---------------------------------------------------------------------------------------------

    def run(self) -> TrainSummary:
        """Train until the budget is spent, a validation scores ``train.stop_at_success`` or a signal asks to
        stop; then test the final policy and best.pt on the held-out test starts."""
        self.open_outputs()
        try:
            with self.stop:
                clock, times = time.perf_counter, self.loop_times
                while not self.done():
                    t0 = clock()
                    obs, action = self.select_action()  # T1.6
                    t1 = clock()
                    transition = self.env_step(obs, action)  # T1.7-8, and T1.4 for each env whose episode ended
                    t2 = clock()
                    self.store(transition)  # T1.9
                    t3 = clock()
                    self.learn()  # T1.10-12
                    t4 = clock()
                    self.outputs.progress.update(self.tc.num_envs)
                    self.periodic()
                    times.add_step((t0, t1, t2, t3, t4, clock()))
                self.save("latest.pt", with_resume_state=True)  # end of the loop, or a signal asked to stop
            if self.stop.signum is not None:
                raise self.interrupted(resume_hint(self.cfg, self.run_dir))
            return self.finish()
        finally:
            self.close()

    def open_outputs(self, label: str = "") -> None:
        """Open the TensorBoard events, figures and progress report (``label`` prefixes the progress lines)."""
        self.outputs = RunOutputs(
            self.run_dir,
            self.tc,
            self.task,
            self.plain_cfg,
            self.state.step,
            self.resumed,
            label,
            self.cfg.eval.figures,
        )

    def interrupted(self, resume_command: str) -> TrainingInterrupted:
        """The error that says which signal stopped the run, where latest.pt is and how to resume."""
        assert self.stop.signum is not None
        return TrainingInterrupted(
            self.stop.signum,
            f"{signal.Signals(self.stop.signum).name} at step {self.state.step}: saved "
            f"{self.ckpt_dir / 'latest.pt'}; resume with: {resume_command}",
        )

    def done(self) -> bool:
        s, tc = self.state, self.tc
        max_episodes = tc.max_episodes if tc.max_episodes is not None else np.inf
        return (
            s.step >= tc.total_steps
            or s.episodes >= max_episodes
            or self.stop.signum is not None
            or reached_stop_score(tc, s.best_score, s.passes_at_stop_score)
        )

    def select_action(self) -> tuple[np.ndarray, np.ndarray]:
        """(normalised s_t, a_t): uniform random actions during the warm-up, else a_t = mu(s_t) + N(t) (eq. 24)
        clipped to the action box."""
        obs = self.scale_obs(self.state.obs)
        return obs, self.action_from(None if self.warming_up() else self.agent.act(obs))

    def warming_up(self) -> bool:
        """Whether this attempt is still in its random-action warm-up (``train.learning_starts``)."""
        return self.state.step - self.state.attempt_start < self.tc.learning_starts

    def action_from(self, mean_action: Optional[np.ndarray]) -> np.ndarray:
        """a_t from mu(s_t) (``mean_action``): mu(s_t) + N(t) clipped to the action box, or, during the warm-up
        (``mean_action`` None), uniform random actions."""
        s = self.state
        if mean_action is None:
            action = self.warmup_rng.uniform(-1.0, 1.0, size=(self.tc.num_envs, self.action_dim)).astype(np.float32)
        else:
            s.exploration = self.noise.sample()
            action = np.clip(mean_action + s.exploration, -1.0, 1.0).astype(np.float32)
        if not np.isfinite(action).all():  # NaN survives the clip; stop before it reaches D
            raise NumericalFault(f"non-finite action at step {s.step}: training stopped; {self._last_good_text()}")
        return action

    def env_step(self, obs: np.ndarray, action: np.ndarray) -> Transition:
        """Execute a_t in every env; count the step, and restart the noise of each env whose episode ended."""
        next_obs, reward, terminated, truncated, info = self.envs.step(self.to_env_action(action))
        ended = terminated | truncated
        real_next = self.scale_obs(true_next_observations(next_obs, info))
        transition = Transition(obs, action, reward, real_next, terminated, ended)
        s = self.state
        s.obs = next_obs
        s.step += self.tc.num_envs
        s.episode_return += reward
        s.episode_length += 1
        if ended.any():
            self.noise.reset(ended)  # T1.4 for the envs whose next episode starts now
            s.recent_returns += s.episode_return[ended].tolist()
            s.recent_lengths += s.episode_length[ended].tolist()
            if "success" in info:
                s.recent_success.extend(np.asarray(info["success"])[ended].tolist())
            s.episodes += int(ended.sum())
            s.episode_return[ended] = 0.0
            s.episode_length[ended] = 0
        return transition

    def store(self, transition: Transition) -> None:
        """Save the transitions into D (with their mirror images under ``train.mirror_transitions``); with n-step
        returns, those whose n rewards are in or whose episode ended."""
        one_step = transition[:5]
        if self.nstep is None:
            if self.mirror is not None:
                self.buffer.add(*mirrored_transitions(*one_step, self.mirror))
            else:
                self.buffer.add(*one_step)
            return
        rows = self.nstep.push(*one_step, transition.ended)
        if self.mirror is not None:
            obs, action, ret, nxt, term = mirrored_transitions(*rows[:5], self.mirror)
            boot = np.concatenate((rows.bootstrap_observations, rows.bootstrap_observations * self.mirror[0]))
            self.buffer.add(obs, action, ret, nxt, term, boot, np.concatenate((rows.discounts, rows.discounts)))
        else:
            self.buffer.add(*rows)

    def learn(self) -> None:
        """Once the warm-up is over: ``updates_per_step`` sampled minibatches, one update each (eqs. 18-23).
        (With n-step returns D is still empty for the first n - 1 vector steps of a run without warm-up.)"""
        if self.learning():
            if self.tuner is None:
                self._update()
            else:
                self.tuner.run(self.updates_per_step, self._update)

    def learning(self) -> bool:
        """Whether this vector step updates: the warm-up is over and D holds a transition."""
        return not self.warming_up() and len(self.buffer) > 0

    def _update(self) -> None:
        for batch in self.buffer.sample_many(self.updates_per_step, self.cfg.agent.batch_size):
            self.state.metrics = self.agent.update(batch)
            self.loop_times.updates += 1

    # ---- periodic work ---------------------------------------------------------------------------------------

    def periodic(self) -> None:
        """Log, validate and checkpoint, each when its next trigger step (kept in the loop state) is reached."""
        if self._due("log"):
            self.log()
        if self._due("eval"):
            self.validate()
        if self._due("checkpoint"):
            self.save(f"step_{self.state.step:09d}.pt")
            self.save("latest.pt", with_resume_state=True)

    def _due(self, job: str) -> bool:
        due = self.state.step >= self.state.next_due[job]
        if due:
            self.state.next_due[job] += self.intervals[job]
        return due

    def log(self) -> None:
        """Scalars to TensorBoard and the progress line: the only host syncs of the loop."""
        s = self.state
        fields = self.outputs.log_charts(s, self.tc.success_window, self.tuner)
        bad_metric = first_non_finite(s.metrics)
        if bad_metric is not None:
            raise NumericalFault(
                f"non-finite {bad_metric[0]} ({bad_metric[1]}) at step {s.step}: training "
                f"stopped; {self._last_good_text()}"
            )
        self.outputs.log_losses(s, fields)

    def validate(self) -> None:
        """Fly the current policy from the validation starts; keep it as best.pt if it replaces the best
        (:func:`~ddpg_uav.training.stop_rules.replaces_best`); start over if the restart rule says so."""
        s = self.state
        results, summary = self.validation(self.tc.eval_episodes, record=4)
        self._last_validation = (s.step, summary)
        self.outputs.log_validation(s.step, summary, self.task, results)
        count_toward_stop(self.tc, s, summary)
        if take_if_best(self.tc, s, summary):
            self.save("best.pt")
        note_attempt_score(self.tc, s, summary)
        if restart_due(self.tc, s):
            self.restart()

    def validation(self, episodes: int, record: int) -> tuple[EpisodeResults, dict[str, Any]]:
        return self.validator.fly(self.policy(), episodes, record)

    def restart(self) -> None:
        """The restart rule (``train.restart_below``): a fresh member from here on, seeded from (seed, attempt):
        new networks, targets and optimizer state (T1.2), an empty replay buffer (T1.1), new noise and warm-up.
        The envs fly on; best.pt and the stop rule's score carry over (every attempt flies the same validation
        starts)."""
        s, cfg = self.state, self.cfg
        best = "none" if s.attempt_best_score is None else f"{s.attempt_best_score:.3f}"
        print(
            f"restart {s.attempt + 1} of {self.tc.max_restarts} at step {s.step}: best validation score {best} of "
            f"this attempt (passes within the stop rule's limits) < train.restart_below={self.tc.restart_below} "
            f"after {s.step - s.attempt_start} transitions",
            flush=True,
        )
        s.attempt += 1
        s.attempt_start, s.attempt_best_score, s.passes_at_stop_score = s.step, None, 0
        streams = SeedStreams.of(cfg.seed, s.attempt)
        torch.manual_seed(streams.agent)
        self._new_member(streams)
        self._last_validation = None  # it flew the weights just dropped
        self.outputs.writer.add_scalar("charts/attempt", s.attempt, s.step)

    # ---- the end ---------------------------------------------------------------------------------------------

    def finish(self) -> TrainSummary:
        """The final validation (best.pt if it replaces the best), then the two test reports on the same test
        starts (:func:`~ddpg_uav.training.end_of_run.test_reports`)."""
        s = self.state
        # best.pt is chosen on validation starts only; the test starts never take part in the choice. A loop that
        # ended on a validation step (a stop score, a budget that is a multiple of eval_every) flew these starts
        # with these same weights a moment ago: the same episodes, not flown twice.
        if self._last_validation is not None and self._last_validation[0] == s.step:
            validation = self._last_validation[1]
        else:
            _, validation = self.validation(self.tc.eval_episodes, record=0)
        best_is_final = take_if_best(self.tc, s, validation)
        if best_is_final:
            self.save("best.pt")
        wall = self.wall_time()
        facts = run_facts(self.tc, s, wall, self.loop_times)
        final_metrics, best_metrics = test_reports(
            self.policy(), self.cfg, self.task, self.run_dir, facts, best_is_final, self._last_good_text()
        )
        self.outputs.log_tests(s.step, {"eval/final_": final_metrics, "eval/best_": best_metrics})
        rolling = float(np.mean(s.recent_success)) if s.recent_success else None
        return TrainSummary(self.run_dir, s.step, s.episodes, wall, rolling, s.best_score, best_metrics, final_metrics)

    def close(self) -> None:
        failing = sys.exc_info()[1] is not None  # closing on the way out of an error: that error is the one to tell
        try:
            if hasattr(self, "outputs"):
                self.outputs.close(failing)
        finally:
            self.envs.close()


def flush_denormal_enabled() -> bool:
    """Whether this thread flushes subnormal floats to zero now (torch has a setter but no getter)."""
    return torch.tensor(1e-39, dtype=torch.float32).mul(1.0).item() == 0.0


@contextlib.contextmanager
def torch_settings_restored() -> Iterator[None]:
    """Puts back torch's thread count and subnormal flushing as they were on entry, however the block ends."""
    threads, flush = torch.get_num_threads(), flush_denormal_enabled()
    try:
        yield
    finally:
        torch.set_num_threads(threads)
        torch.set_flush_denormal(flush)


def _restoring_torch_settings(fn: Callable[[Config, Path], TrainSummary]) -> Callable[[Config, Path], TrainSummary]:
    """``train`` sets torch's thread count and subnormal flushing for its run (``train.torch_threads``,
    ``train.flush_denormal``); this puts back the caller's on the way out, however the run ends."""

    @functools.wraps(fn)
    def wrapper(cfg: Config, run_dir: Path) -> TrainSummary:
        with torch_settings_restored():
            return fn(cfg, run_dir)

    return wrapper


@_restoring_torch_settings
def train(cfg: Config, run_dir: Path) -> TrainSummary:
    """Train ``cfg`` into ``run_dir`` (:class:`Trainer`); with ``cfg.train.resume`` set, continue the run saved in
    ``<resume>/checkpoints/latest.pt`` (normally ``run_dir`` itself) exactly where it stopped; a run whose final
    evaluation is already written does nothing.

    Raises :class:`~ddpg_uav.errors.TrainingInterrupted` (SIGINT/SIGTERM, after writing latest.pt),
    :class:`~ddpg_uav.errors.NumericalFault`, :class:`~ddpg_uav.errors.RunDirError`,
    :class:`~ddpg_uav.errors.ConfigError` / :class:`~ddpg_uav.errors.CheckpointError` (a resume that does not fit).
    """
    started = time.perf_counter()
    check_env_id(cfg.task)
    prepare_run_dir(run_dir)
    if cfg.train.resume:
        data = load_resume_checkpoint(cfg.train.resume)
        finished = finished_summary(data, cfg.train, run_dir)
        if finished is not None:
            return finished
        trainer = Trainer(cfg, run_dir, started)
        with restoring_from(Path(cfg.train.resume) / FINAL_CHECKPOINT):  # a hand-edited latest.pt: one line
            trainer.load_state_dict(data, source=Path(cfg.train.resume))
    else:
        if not cfg.train.save_buffer:  # a resume says it once, in load_state_dict
            warnings.warn(
                "train.save_buffer=false: checkpoints leave out the replay buffer, so a resumed run will "
                "not match an uninterrupted run",
                ResumeNotExactWarning,
                stacklevel=3,
            )
        trainer = Trainer(cfg, run_dir, started)
    return trainer.run()
