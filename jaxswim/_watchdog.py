"""A watchdog for long computations: a call that stops making progress ends with a clear error.

A deadlock inside XLA's CPU runtime (docs/theory/steady-state.md, "A stall in jaxlib's CPU
LAPACK kernels") shows as a process whose threads all wait and whose CPU time stops
advancing, while the main thread waits for a result. :func:`watchdog` runs a block of work
with a monitor thread that reads the process's CPU time once a second; when it has not
advanced for ``stall_s`` seconds, the monitor sends ``SIGUSR2`` to the main thread. jaxlib
checks for Python signals every 200 ms while it waits for a result, so the handler's
:class:`Stalled` error ends the wait and propagates from the call: the caller gets an error
naming the cause and the workaround, and a sweep keeps every chunk it had finished.

The stall time is ``$JAXSWIM_STALL_SECONDS`` (default 120 s; ``0`` switches the watchdog
off). The watchdog is only armed in the main thread and only around computations: never
around a deliberate wait (a sweep waiting for another process's parts).
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
import time

STALL_ENV = "JAXSWIM_STALL_SECONDS"
DEFAULT_STALL_S = 120.0


class Stalled(RuntimeError):
    """XLA stopped making progress (no CPU time used for the stall time) inside a call."""


def stall_seconds() -> float:
    """The watchdog's stall time [s] from ``$JAXSWIM_STALL_SECONDS`` (``0``: off)."""
    raw = os.environ.get(STALL_ENV, "").strip()
    if not raw:
        return DEFAULT_STALL_S
    try:
        value = float(raw)
    except ValueError:
        raise ValueError(f"{STALL_ENV} must be a number of seconds; got {raw!r}") from None
    if not value >= 0:
        raise ValueError(f"{STALL_ENV} must be >= 0; got {raw!r}")
    return value


_depth = threading.local()


@contextlib.contextmanager
def watchdog(what: str, stall_s: float | None = None):
    """Run the ``with`` block under the watchdog.

    **Arguments:** ``what``: the computation, for the error message (e.g. ``"steady
    state"``); ``stall_s``: seconds without CPU progress that count as a stall (default
    :func:`stall_seconds`; ``0`` disables).

    **Raises:** :class:`Stalled` (a ``RuntimeError``) when the process stops using CPU time
    for ``stall_s`` seconds inside the block. Nested blocks share the outermost monitor.
    """
    stall_s = stall_seconds() if stall_s is None else float(stall_s)
    nested = getattr(_depth, "n", 0) > 0
    if (stall_s <= 0 or nested or threading.current_thread() is not threading.main_thread()
            or not hasattr(signal, "pthread_kill")):
        _depth.n = getattr(_depth, "n", 0) + 1
        try:
            yield
        finally:
            _depth.n -= 1
        return
    fired = threading.Event()
    done = threading.Event()
    message = (f"XLA stopped making progress during the {what}: the process used no CPU time "
               f"for {stall_s:g} s (a deadlock in XLA's CPU runtime, every thread waiting; "
               "docs/theory/steady-state.md, \"A stall in jaxlib's CPU LAPACK kernels\"). "
               "Install a jaxlib outside 0.10.0-0.11.0, or run with PJRT_NPROC=1; "
               f"{STALL_ENV} sets the stall time")

    def handler(signum, frame):
        if fired.is_set() and not done.is_set():
            raise Stalled(message)

    def monitor(main_id):
        last, still_since = time.process_time(), time.monotonic()
        while not done.wait(1.0):
            now = time.process_time()
            if now - last > 0.02:  # the monitor itself uses microseconds a poll
                last, still_since = now, time.monotonic()
            elif time.monotonic() - still_since >= stall_s:
                fired.set()
                signal.pthread_kill(main_id, signal.SIGUSR2)
                return

    previous = signal.signal(signal.SIGUSR2, handler)
    thread = threading.Thread(target=monitor, args=(threading.get_ident(),),
                              name="jaxswim-watchdog", daemon=True)
    _depth.n = 1
    thread.start()
    try:
        yield
    finally:
        done.set()
        thread.join()
        _depth.n = 0
        signal.signal(signal.SIGUSR2, previous)
