"""Interrupts, termination, cancellation and the wall-clock budget of a run.

The compiled engine runs in machine code that Python's signal handlers cannot enter; an
interrupt that lands while numba converts the arrays a compiled call returns crashes the
process. So while a run is on the compiled engine, SIGINT (Ctrl-C) and SIGTERM (what
``timeout`` and service managers send) are only *recorded* (:class:`Guard`); the engine
returns to Python every few thousand steps (:data:`CHUNK`), and there the recorded signal
is acted on, in plain Python, where unwinding is safe: SIGINT raises
:class:`KeyboardInterrupt`, SIGTERM calls the handler that was in place before the run (or
raises ``SystemExit(143)`` where that was the default action). The same checks end a run
whose wall-clock budget (``solver.max_seconds``) is spent, and one that another thread
cancelled (a batch interrupted by the user).

Handlers can only be set in the main thread; in other threads (the workers of a batch) the
guard records nothing and cancellation comes through the batch's event.
"""

from __future__ import annotations

import signal
import threading
import time
from types import FrameType, TracebackType
from typing import Any

try:  # the C functions the signal module wraps in enums: 1 us a run instead of 20
    import _signal as _handlers
except ImportError:  # pragma: no cover - an interpreter without it
    _handlers = signal  # type: ignore[assignment]

CHUNK = 2000
"""Integration steps between two returns of the compiled engine to Python."""

_SIGNALS = (int(signal.SIGINT), int(signal.SIGTERM))


class Guard:
    """Record SIGINT and SIGTERM during a run; act on them at :meth:`check`.

    Also holds the run's deadline (``time.monotonic()`` seconds; None: none) and an optional
    cancellation event.
    """

    def __init__(self, max_seconds: float | None = None,
                 cancel: threading.Event | None = None) -> None:
        self.deadline = None if max_seconds is None else time.monotonic() + max_seconds
        self.max_seconds = max_seconds
        self.cancel = cancel
        self.pending: int | None = None
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> Guard:
        if threading.current_thread() is threading.main_thread():
            for sig in _SIGNALS:
                self._previous[sig] = _handlers.getsignal(sig)
                _handlers.signal(sig, self._record)
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self._restore()
        if exc_type is None:
            self.raise_pending()

    def _record(self, signum: int, frame: FrameType | None) -> None:
        if self.pending is None:
            self.pending = signum

    def _restore(self) -> None:
        for sig, handler in self._previous.items():
            _handlers.signal(sig, handler)
        self._previous.clear()

    def raise_pending(self) -> None:
        """Act on a recorded signal: as its previous handler would, in plain Python."""
        signum, self.pending = self.pending, None
        if signum is None:
            return
        self._restore()
        if signum == signal.SIGINT:
            raise KeyboardInterrupt
        previous = signal.getsignal(signum)
        if callable(previous):
            previous(signum, None)
        if previous != signal.SIG_IGN:
            raise SystemExit(128 + signum)

    def excuse(self, seconds: float) -> None:
        """Leave ``seconds`` (a compile of the engine) out of the budget."""
        if self.deadline is not None:
            self.deadline += seconds

    def out_of_time(self) -> bool:
        """Whether the run's wall-clock budget is spent."""
        return self.deadline is not None and time.monotonic() > self.deadline

    def check(self) -> None:
        """Between two chunks of integration: act on a signal or a cancellation."""
        if self.pending is not None:
            self.raise_pending()
        if self.cancel is not None and self.cancel.is_set():
            raise KeyboardInterrupt
