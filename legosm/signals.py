"""SIGINT / SIGTERM for the command-line tools: unwind like Ctrl-C, so every temporary output is removed.

A ``kill`` (SIGTERM, what a job scheduler or ``timeout`` sends) would otherwise end the process at once and
leave its temporary folders behind; with :func:`install` it raises :class:`Interrupted` in the main thread, the
``finally`` blocks of :mod:`legosm.io.atomic` remove the half-written outputs, and the CLI exits 130 / 143 with
one line saying how to resume. A SIGKILL cannot be caught: its leftovers are removed by the next write to the
same folder (:func:`legosm.io.atomic.remove_stale`).
"""
from __future__ import annotations

import signal

__all__ = ["Interrupted", "install", "exit_code", "message", "interruption"]


class Interrupted(KeyboardInterrupt):
    """Raised in the main thread on SIGTERM (SIGINT raises KeyboardInterrupt itself)."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _raise(signum, frame):  # noqa: ARG001 - signal handler signature
    raise Interrupted(signum)


def install() -> None:
    """SIGTERM raises :class:`Interrupted`, SIGINT KeyboardInterrupt (call from the main thread, at a CLI's start).

    SIGINT is set explicitly: a process started in the background of a non-interactive shell (a CI job, ``cmd &``)
    inherits SIGINT ignored, and Python then installs no handler, so ``kill -INT`` would do nothing."""
    signal.signal(signal.SIGTERM, _raise)
    signal.signal(signal.SIGINT, signal.default_int_handler)


def interruption(exc: BaseException) -> KeyboardInterrupt | None:
    """The KeyboardInterrupt / :class:`Interrupted` behind ``exc``, if any: a signal that arrives while a C
    extension calls back into Python (numba unpickling a cached kernel at start-up) comes out as a SystemError
    whose cause chain holds it."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None


def exit_code(exc: KeyboardInterrupt) -> int:
    """128 + the signal number: 130 for SIGINT (Ctrl-C), 143 for SIGTERM."""
    return 128 + getattr(exc, "signum", signal.SIGINT)


def message(prog: str, exc: KeyboardInterrupt, resume: str) -> str:
    """The one line a CLI prints when interrupted."""
    name = "SIGTERM" if getattr(exc, "signum", None) == signal.SIGTERM else "SIGINT"
    return f"{prog}: interrupted by {name}: no partial output was left; {resume}"
