"""A live camera's background reader: a thread that keeps reading the device and keeps only the
newest result, so that ``grab()`` need not wait when a frame has already come.

A live camera's read blocks until its next frame comes (a frame interval, or the fetch's
timeout when none comes). Read on demand, every ``grab()`` would hold the caller (the tree's
tick, and with it the safety guard) for that long. :class:`FrameReader` makes the wait the
thread's: ``ready()`` says whether a result is waiting, ``take()`` hands it out at once, or
else waits for the next one (bounded by ``timeout_s``, as one read was).

A result is a frame (its mono8 image and when it arrived, on the camera's clock) or a drop (why
no frame came); a newer one replaces it (a drop too: a camera that stopped delivering must not
be served a stale frame). A device error ends the thread and is raised by every ``take()``
from then on (the camera must be connected again), never lost and never a traceback of the
thread's own. After a drop the next read starts no sooner than ``timeout_s`` after the one
that dropped (a device that fails at once is not read in a busy loop).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from bt_grasp.errors import DriverError

# How long stop() waits, beyond the reader's own timeout_s, for the read in flight to return.
STOP_GRACE_S = 1.0


@dataclass(frozen=True)
class Reading:
    """One result of the device: a mono8 image, or why no frame came (a dropped frame)."""

    result: np.ndarray | str
    stamp_s: float  # when it came (the camera's clock)


class FrameReader:
    """Reads ``read()`` in a thread, keeping the newest result.

    ``read()`` blocks for at most about ``timeout_s`` and returns a mono8 image or a string (why
    no frame came); it raises a DriverError for a device error (anything else it raises is a
    bug, handed to ``take()`` as it is). ``clock`` stamps each result when it comes.
    """

    def __init__(self, read: Callable[[], np.ndarray | str], clock: Any, timeout_s: float, name: str) -> None:
        self._read = read
        self.clock = clock
        self.timeout_s = timeout_s
        self.name = name
        self._cond = threading.Condition()
        self._latest: Reading | None = None  # the newest result not yet taken
        self._error: Exception | None = None  # what ended the thread
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        """Start reading (a daemon thread named ``name``: a read that hangs does not keep the
        interpreter from exiting)."""
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name=self.name, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            began = time.monotonic()
            try:
                result = self._read()
            except Exception as exc:  # not handled here: every take() raises it, in the caller
                with self._cond:
                    self._error = exc
                    self._cond.notify_all()
                return
            reading = Reading(result, self.clock.now_s())
            with self._cond:
                self._latest = reading
                self._cond.notify_all()
            if isinstance(result, str):
                self._stop.wait(self.timeout_s - (time.monotonic() - began))

    def _waiting(self) -> bool:
        return self._latest is not None or self._error is not None

    def ready(self) -> bool:
        """A result (or the error that ended the thread) is waiting: take() returns at once."""
        with self._cond:
            return self._waiting()

    def take(self) -> Reading:
        """The newest result, waiting up to ``timeout_s`` for one when none is waiting (then a
        drop: no frame within timeout_s); raises the error that ended the thread."""
        with self._cond:
            if not self._cond.wait_for(self._waiting, self.timeout_s):
                return Reading(f"no frame within {self.timeout_s} s", self.clock.now_s())
            if self._error is not None:
                raise self._error
            reading, self._latest = self._latest, None
            assert reading is not None
            return reading

    def stop(self) -> None:
        """Stop the thread and wait for it (the read in flight returns within its bound)."""
        self._stop.set()
        thread, self._thread = self._thread, None
        if thread is None:
            return
        wait_s = self.timeout_s + STOP_GRACE_S
        thread.join(wait_s)
        if thread.is_alive():
            raise DriverError(
                f"camera: the reader's read has not returned in {wait_s:.1f} s: the device is left open"
            )
