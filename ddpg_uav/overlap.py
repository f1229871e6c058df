"""The updates of one vector step on a second thread while the main thread acts and steps the envs.

``train.overlap_updates``: on a machine where the update takes one core (``train.torch_threads=1``, the automatic
choice on 2 CPUs), the other core would sit idle while it runs. The loop then runs as

    act a_{k+1} = mu_stale(s_{k+1}) + N,  step the envs      (main thread)
    updates of vector step k                                  (update thread, at the same time)
    wait for them; store transition k+1; mu_stale <- mu; start the updates of step k+1

so the actor that acts is the one before the last vector step's updates (``updates_per_step`` updates behind
Table 1's, which acts with the actor just updated). Torch's kernels release the GIL, NumPy's env step mostly
does not; what the overlap buys is measured in docs/performance.md. The schedule does not depend on the threads'
timing: the buffer is written only while no update runs, and the stale actor is copied only then, so a run is
the same bit for bit on every repeat (tests/test_overlap.py).
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Optional, TypeVar

import torch
from torch import nn

ModuleT = TypeVar("ModuleT", bound=nn.Module)


def _init_update_thread(flush_denormal: bool, threads: int) -> None:
    # The FTZ/DAZ flags are a per-thread CPU state and the thread count a per-thread OpenMP setting: the update
    # thread takes the main thread's, so its kernels compute what they would compute there.
    torch.set_flush_denormal(flush_denormal)
    torch.set_num_threads(threads)


class BackgroundUpdates:
    """One update job at a time on a thread of its own: :meth:`submit`, then :meth:`wait` before touching
    anything the job reads or writes (the agent, the buffer, the update metrics)."""

    def __init__(self, flush_denormal: bool) -> None:
        self._pool = ThreadPoolExecutor(
            1,
            thread_name_prefix="ddpg-update",
            initializer=_init_update_thread,
            initargs=(flush_denormal, torch.get_num_threads()),
        )
        self._pending: Optional[Future[None]] = None

    def submit(self, job: Callable[[], None]) -> None:
        if self._pending is not None:
            raise RuntimeError("an update job is still running: wait() for it first")
        self._pending = self._pool.submit(job)

    def wait(self) -> None:
        """Block until the running job (if any) is done; its exception, if it raised, is raised here."""
        pending, self._pending = self._pending, None
        if pending is not None:
            pending.result()

    def close(self) -> None:
        """Wait for the running job without raising its exception again, and stop the thread."""
        self._pending = None
        self._pool.shutdown(wait=True)


def stale_copy(actor: ModuleT) -> ModuleT:
    """A copy of the actor that acts while the real one is updated (no gradients, its own storage)."""
    twin = copy.deepcopy(actor)
    twin.requires_grad_(False)
    return twin


@torch.no_grad()
def copy_weights(dst: nn.Module, src: nn.Module) -> None:
    """dst's parameters and buffers (batch-norm statistics) <- src's, in place."""
    for target, source in zip([*dst.parameters(), *dst.buffers()], [*src.parameters(), *src.buffers()]):
        target.copy_(source)
