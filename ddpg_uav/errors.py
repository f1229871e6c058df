"""Every exception and warning class of the package, in the bottom layer so that any module may raise them.

Each is raised with a one-line message naming the problem; the command-line modules turn them into that line
on stderr and an exit status (``ddpg_uav.cli.train``: config 2, numerical 3, I/O 4, signals 128 + signum).
"""

from __future__ import annotations


class ConfigError(ValueError):
    """A configuration value outside its allowed range; the message is one line naming the key."""


class CheckpointError(ValueError):
    """A checkpoint that cannot be used: unsafe, corrupt, of another format, or of another shape."""


class RunDirError(OSError):
    """The run directory or a checkpoint in it cannot be written; the message is one line."""


class NumericalFault(FloatingPointError):
    """A non-finite action, loss, Q value or weight; the message names the step and the quantity."""


class TrainingInterrupted(Exception):
    """SIGINT / SIGTERM stopped the loop; latest.pt was written. ``exit_code`` is 128 + the signal number."""

    def __init__(self, signum: int, message: str) -> None:
        super().__init__(message)
        self.signum = signum
        self.exit_code = 128 + signum


class ResumeNotExactWarning(UserWarning):
    """A resumed run will not match an uninterrupted one (no replay buffer saved, or a generic gym env)."""


class SlowPrecisionWarning(UserWarning):
    """``agent.precision=bfloat16`` on a device without native bfloat16 matrix units: it runs, slower than float32."""


class SweepError(RuntimeError):
    """A job that must not run as asked (its dir holds a finished run of another config)."""


class AggregateError(ValueError):
    """Nothing to aggregate (not a multirun dir); the message is one line."""


def error_line(err: BaseException) -> str:
    """``Type: first line of the message`` (what the aggregate prints for a failed job)."""
    if isinstance(err, JobFailed):
        return str(err)
    message = str(err).strip().splitlines()
    return f"{type(err).__name__}: {message[0]}" if message else type(err).__name__


def os_error_line(err: OSError) -> str:
    """An OSError on one line: ``<file>: <reason>`` where it names a file, else its message."""
    if err.strerror is None:
        return error_line(err).partition(": ")[2] or type(err).__name__
    return f"{err.filename}: {err.strerror}" if err.filename else err.strerror


class JobFailed(RuntimeError):
    """Training ended through ``sys.exit``; the message is the error it exited on.

    The CLI turns each known failure into a line on stderr and an exit status, inside the ``except`` block that
    caught it, so the original exception is the ``SystemExit``'s ``__context__``.
    """

    def __init__(self, exit_: SystemExit) -> None:
        cause = exit_.__context__
        code = exit_.code
        self.exit_code = code if isinstance(code, int) else 1
        # 128 + SIGINT / SIGTERM: the run was stopped by a signal and saved latest.pt (a rerun resumes it)
        self.interrupted = self.exit_code in (130, 143) or isinstance(cause, KeyboardInterrupt)
        reason = error_line(cause) if cause is not None else "no error recorded"
        super().__init__(f"{reason} (training exited with status {self.exit_code})")
