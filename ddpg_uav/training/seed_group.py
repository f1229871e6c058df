"""Seeds side by side (``train.num_seeds=N``): the members seed, seed + 1, ..., seed + N - 1 of one config trained
in one process, their gradient steps batched over a member axis (:class:`~ddpg_uav.agent.members.Members`).

Each member is a :class:`MemberTrainer`: a :class:`~ddpg_uav.training.loop.Trainer` of its own seed with its own
envs, replay buffer, noise, generators, loop state, validation, stop rule, restart rule and ``best.pt``, writing a
complete run dir ``<run dir>/seed_<its seed>/`` in a single run's layout (its config says ``seed=<its seed>``,
``train.num_seeds=1``), so ``make eval RUN=``, ``make export RUN=``, ``load_policy``, TensorBoard and even a resume
of that member alone read it as a single run. Only the networks are shared out: member k's agent is a view
(:class:`MemberAgent`) of member k of one ``Members``. :class:`SeedGroup` runs the members' loops in lockstep, one
vector step each per turn:

1. a_t = mu(s_t) + N(t) of every exploring member from one batched forward pass (``Members.act``);
2. each member's envs step and its transitions go into its own D;
3. every member past its warm-up samples its own minibatches, and one ``Members.update`` per update takes every
   such member's step (eqs. 18, 21, 23); a member that has stopped is out of the batch and costs nothing;
4. each member logs, validates and checkpoints on its own schedule; a member whose run is over (budget or stop
   score) writes its latest.pt and its test reports at once, and leaves the group.

A member's numbers equal a single run of its seed to float32 rounding, not bit for bit (a batched product sums in
another order: ``members.py``); ``train.num_seeds=1`` is the single run itself. The parent dir holds
``seed_group.json`` (the group's config and members: what ``train.resume=<parent dir>`` reads) and, once every
member has ended, ``members.md`` / ``members.json``: one row per member and the across-seed summary
(:mod:`~ddpg_uav.evaluation.seed_records`). SIGINT / SIGTERM saves every running member's latest.pt; a resume of
the parent dir continues every member exactly where it stopped. A numerical fault stops its member only (its
latest.pt stays the last good one); the others train on, and the command exits 3 at the end.
"""

from __future__ import annotations

import copy
import json
import signal
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

import numpy as np
from omegaconf import OmegaConf

from ddpg_uav.agent.fast.threads import ThreadChoice, ThreadTuner
from ddpg_uav.agent.members import Members, stack_batches
from ddpg_uav.agent.networks import Actor
from ddpg_uav.config import Config, to_plain
from ddpg_uav.errors import NumericalFault, TrainingInterrupted
from ddpg_uav.evaluation.seed_records import markdown, seed_record, summarize_seeds
from ddpg_uav.files import atomic_write
from ddpg_uav.tasks import Task
from ddpg_uav.training.checkpoint import restoring_from
from ddpg_uav.training.end_of_run import finished_summary
from ddpg_uav.training.factories import make_threads
from ddpg_uav.training.layout import FINAL_CHECKPOINT, GROUP_MANIFEST, member_dir, prepare_run_dir
from ddpg_uav.training.loop import Trainer, torch_settings_restored
from ddpg_uav.training.outputs import StopSignals
from ddpg_uav.training.resume import load_resume_checkpoint
from ddpg_uav.training.run import resume_hint
from ddpg_uav.training.state import SeedStreams, TrainSummary

MEMBERS_TABLE = "members.md"
MEMBERS_JSON = "members.json"


def member_config(cfg: Config, k: int, resume: Optional[Path]) -> Config:
    """Member ``k``'s config: the group's, with ``seed + k``, one seed, and ``train.resume`` its own dir when it
    continues (``resume``) or none."""
    member = copy.deepcopy(cfg)
    member.seed = cfg.seed + k
    member.train.num_seeds = 1
    member.train.resume = None if resume is None else str(resume)
    return member


class MemberAgent:
    """Member ``index`` of ``members``, seen as the ``DDPG`` a trainer talks to: its actor for a policy and its
    checkpoint state (``DDPG.state_dict()``'s layout). Acting and the update are the group's, batched over the
    members (:meth:`SeedGroup._act`, :meth:`SeedGroup.learn`)."""

    def __init__(self, members: Members, index: int) -> None:
        self.members, self.index = members, index

    @property
    def actor(self) -> Actor:
        """A fresh copy of the member's actor (a policy flies it; the member trains on)."""
        return self.members.member_actor(self.index)

    def state_dict(self) -> dict[str, Any]:
        return self.members.member_state_dict(self.index)

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.members.load_member_state_dict(self.index, state)

    def products_summary(self) -> Optional[str]:
        return None


class MemberTrainer(Trainer):
    """One member's :class:`Trainer`: its own parts and run dir; once attached to the group's ``Members`` its agent
    is a :class:`MemberAgent` and a restart (``train.restart_below``) loads the fresh agent into its slot. The
    group chooses the thread count once for all members."""

    members: Optional[Members] = None
    index = 0
    finished_as: Optional[TrainSummary] = None  # on a resume: the summary of a member that had already finished

    def _make_threads(self, update_cost: float) -> tuple[Optional[ThreadChoice], Optional[ThreadTuner]]:
        return None, None

    def _announce_products(self) -> None:
        pass

    def _new_member(self, streams: SeedStreams) -> None:
        super()._new_member(streams)
        if self.members is not None:  # a restart: the fresh agent takes this member's slot
            self.members.load_member_state_dict(self.index, self.agent.state_dict())
            self.agent = MemberAgent(self.members, self.index)  # type: ignore[assignment]

    def attach(self, members: Members, index: int) -> None:
        """From now on this member learns as member ``index`` of ``members`` (which already holds its agent)."""
        self.members, self.index = members, index
        self.agent = MemberAgent(members, index)  # type: ignore[assignment]


@dataclass
class GroupSummary:
    """How a group ended: each member's summary (None where a fault stopped it, with its error line)."""

    run_dir: Path
    seeds: list[int]
    summaries: list[Optional[TrainSummary]]
    errors: dict[int, str] = field(default_factory=dict)
    table: str = ""

    @property
    def failed(self) -> bool:
        return bool(self.errors)


class SeedGroup:
    """``train.num_seeds`` members trained side by side into ``run_dir`` (module docstring)."""

    def __init__(self, cfg: Config, run_dir: Path, started: Optional[float] = None) -> None:
        self.started = time.perf_counter() if started is None else started
        self.cfg, self.run_dir, self.tc = cfg, Path(run_dir), cfg.train
        self.seeds = [cfg.seed + k for k in range(self.tc.num_seeds)]
        self.resuming = cfg.train.resume is not None
        self.trainers = [self._member(k) for k in range(len(self.seeds))]
        self.summaries: list[Optional[TrainSummary]] = [t.finished_as for t in self.trainers]
        self.errors: dict[int, str] = {}
        self.members = Members.from_agents([t.agent for t in self.trainers])
        for k, trainer in enumerate(self.trainers):
            trainer.attach(self.members, k)
        first = self.trainers[0]
        self.threads, self.tuner = make_threads(self.tc, first.device, first.update_cost * len(self.seeds))
        self.updates_per_step = first.updates_per_step
        self.stop = StopSignals()
        print(
            f"seeds side by side: {len(self.seeds)} members (seeds {self.seeds[0]}-{self.seeds[-1]}) in one "
            f"process, run dirs {self.run_dir}/seed_<seed>/"
            " (agent.onednn_min_width does not apply: every product is a batched torch product)",
            flush=True,
        )
        self._write_manifest()

    def _member(self, k: int) -> MemberTrainer:
        """Member ``k``'s trainer: a fresh one, or on a resume the one its latest.pt holds (its summary if it had
        already finished)."""
        directory = member_dir(self.run_dir, self.seeds[k])
        prepare_run_dir(directory)
        saved = self.resuming and (directory / FINAL_CHECKPOINT).is_file()
        cfg = member_config(self.cfg, k, directory if saved else None)
        trainer = MemberTrainer(cfg, directory, self.started)
        if saved:
            data = load_resume_checkpoint(str(directory))
            with restoring_from(directory / FINAL_CHECKPOINT):
                trainer.load_state_dict(data, source=directory)
            trainer.finished_as = finished_summary(data, cfg.train, directory)
        else:
            _write_member_config(cfg, directory)
        return trainer

    def _write_manifest(self) -> None:
        if self.resuming:
            return  # the record of the group as it started
        record = {"config": to_plain(self.cfg), "seeds": self.seeds}
        atomic_write(self.run_dir / GROUP_MANIFEST, json.dumps(record, indent=2) + "\n")

    # ---- the loop --------------------------------------------------------------------------------------------

    def running(self) -> list[MemberTrainer]:
        return [t for k, t in enumerate(self.trainers) if self.summaries[k] is None and k not in self.errors]

    def run(self) -> GroupSummary:
        """Train every member to its end (module docstring), then write the members' table."""
        for trainer in self.running():
            trainer.stop = self.stop
            trainer.open_outputs(label=f"seed {trainer.cfg.seed}")
        try:
            with self.stop:
                while True:
                    self._end_finished_members()
                    running = self.running()
                    if not running or self.stop.signum is not None:
                        break
                    self.step(running)
                if self.stop.signum is not None:
                    raise self._interrupted()
        finally:
            for trainer in self.running():
                trainer.close()
        return self._summary()

    def step(self, running: list[MemberTrainer]) -> None:
        """One vector step of every running member (module docstring, 1-4)."""
        clock = time.perf_counter
        t0 = clock()
        acting = self._act(running)
        t1 = clock()
        transitions = [(t, t.env_step(obs, action)) for t, obs, action in acting]
        t2 = clock()
        for trainer, transition in transitions:
            trainer.store(transition)
        t3 = clock()
        self.learn([t for t, _ in transitions])
        t4 = clock()
        for trainer, _ in transitions:
            trainer.outputs.progress.update(self.tc.num_envs)
            self._guarded(trainer, trainer.periodic)
        end = clock()
        for trainer, _ in transitions:
            trainer.loop_times.add_step((t0, t1, t2, t3, t4, end))

    def _act(self, running: list[MemberTrainer]) -> list[tuple[MemberTrainer, np.ndarray, np.ndarray]]:
        """(member, normalised s_t, a_t) of every running member, mu(s_t) from one batched forward pass."""
        obs = [t.scale_obs(t.state.obs) for t in running]
        exploring = [not t.warming_up() for t in running]
        means: Optional[np.ndarray] = None
        if any(exploring):
            rows = np.zeros((self.members.num_members, *np.shape(obs[0])), np.float32)
            for trainer, o, on in zip(running, obs, exploring):
                if on:
                    rows[trainer.index] = o
            means = self.members.act(rows)
        acting = []
        for trainer, o, on in zip(running, obs, exploring):
            mean = means[trainer.index] if on and means is not None else None
            action = self._guarded(trainer, lambda t=trainer, m=mean: t.action_from(m))
            if action is not None:
                acting.append((trainer, o, action))
        return acting

    def learn(self, stepped: list[MemberTrainer]) -> None:
        """One ``Members.update`` per update of every member past its warm-up (T1.10-12 of each)."""
        learners = [t for t in stepped if t.index not in self.errors and t.learning()]
        if not learners:
            return
        active = tuple(t.index for t in learners)
        if active != self.members.active:
            self.members.set_active(active)
        if self.tuner is None:
            self._update(learners)
        else:
            self.tuner.run(self.updates_per_step, lambda: self._update(learners))

    def _update(self, learners: list[MemberTrainer]) -> None:
        batch_size = self.cfg.agent.batch_size
        samples = [t.buffer.sample_many(self.updates_per_step, batch_size) for t in learners]
        for u in range(self.updates_per_step):
            batches: list[Any] = [s[u] for s in samples]  # of one kind: every member's buffer is built alike
            metrics = self.members.update(stack_batches(batches))
        for trainer in learners:
            trainer.state.metrics = metrics.of(trainer.index)
            trainer.loop_times.updates += self.updates_per_step

    def _guarded(self, trainer: MemberTrainer, work: Any) -> Any:
        """``work()``; a numerical fault stops this member only (its line is printed and kept for the end)."""
        try:
            return work()
        except NumericalFault as err:
            k = trainer.index
            self.errors[k] = str(err)
            print(f"seed {trainer.cfg.seed}: numerical fault: {err}; the other members train on", flush=True)
            trainer.close()
            return None

    def _end_finished_members(self) -> None:
        """Every running member whose run is over (not by a signal): its latest.pt and test reports, now."""
        if self.stop.signum is not None:
            return
        for trainer in self.running():
            if trainer.done():
                summary = self._guarded(trainer, lambda t=trainer: _finished(t))
                if summary is not None:
                    self.summaries[trainer.index] = summary
                    trainer.close()
                    print(_member_line(trainer.cfg.seed, summary), flush=True)

    def _interrupted(self) -> TrainingInterrupted:
        running = self.running()
        for trainer in running:
            trainer.save("latest.pt", with_resume_state=True)
        assert self.stop.signum is not None
        steps = sorted({t.state.step for t in running})
        return TrainingInterrupted(
            self.stop.signum,
            f"{signal.Signals(self.stop.signum).name} at step {'/'.join(map(str, steps))}: saved the latest.pt of "
            f"{len(running)} running member(s) under {self.run_dir}; resume with: "
            f"{resume_hint(self.cfg, self.run_dir)}",
        )

    def _summary(self) -> GroupSummary:
        records = []
        for k, seed in enumerate(self.seeds):
            record = seed_record(member_dir(self.run_dir, seed))
            record["seed"] = seed
            if k in self.errors:
                record["status"] = "numerical fault"
            records.append(record)
        stats = summarize_seeds(records)
        task = Task.from_config(self.cfg.task).name
        command = f'make train TASK={task} ARGS="seed={self.cfg.seed} train.num_seeds={len(self.seeds)}"'
        table = markdown(task, stats, records, command, seeds="seeds side by side")
        atomic_write(self.run_dir / MEMBERS_TABLE, table)
        payload = {"command": command, "summary": stats, "per_seed": records}
        atomic_write(self.run_dir / MEMBERS_JSON, json.dumps(payload, indent=2, default=str) + "\n")
        return GroupSummary(self.run_dir, self.seeds, self.summaries, self.errors, table)


def _finished(trainer: MemberTrainer) -> TrainSummary:
    """A member's end, as a single run ends: latest.pt, then the final validation and the test reports."""
    trainer.save("latest.pt", with_resume_state=True)
    return trainer.finish()


def _write_member_config(cfg: Config, directory: Path) -> None:
    """The member's ``.hydra/config.yaml``, as a single run of its seed records its config."""
    (directory / ".hydra").mkdir(parents=True, exist_ok=True)
    atomic_write(directory / ".hydra" / "config.yaml", OmegaConf.to_yaml(OmegaConf.create(to_plain(cfg))))


def _member_line(seed: int, summary: TrainSummary) -> str:
    m = summary.metrics
    ratio = m.get("time_ratio_mean")
    ratio_text = f", time over the optimum {ratio:.3f}x" if isinstance(ratio, (int, float)) else ""
    return (
        f"seed {seed} done: {summary.steps} steps in {summary.wall_time_s:.0f} s; best.pt test success "
        f"{m.get('success_rate', float('nan')):.3f}{ratio_text} -> {summary.run_dir}"
    )


def group_closing_lines(summary: GroupSummary) -> str:
    """What a finished group prints: the members' table, where it is, and how to read the members."""
    lines = [
        summary.table.rstrip(),
        f"members' table: {summary.run_dir / MEMBERS_TABLE}",
        f"run dir: {summary.run_dir}",
    ]
    for k, error in summary.errors.items():
        lines.append(f"seed {summary.seeds[k]}: numerical fault: {error}")
    lines.append(f"evaluate a member: make eval RUN={member_dir(summary.run_dir, summary.seeds[0])}")
    lines.append("tensorboard: make tensorboard")
    return "\n".join(lines)


def train_seeds(cfg: Config, run_dir: Path) -> GroupSummary:
    """Train ``cfg``'s ``train.num_seeds`` members side by side into ``run_dir``; with ``train.resume`` (the parent
    dir) continue each where it stopped. Raises as :func:`~ddpg_uav.training.loop.train` does."""
    started = time.perf_counter()
    prepare_run_dir(run_dir)
    with torch_settings_restored():
        return SeedGroup(cfg, run_dir, started).run()
