"""A camera that hands out queued images (a ``None`` entry is a dropped frame)."""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from typing import Any

import numpy as np

from bt_grasp.datatypes import Frame
from bt_grasp.drivers.testing.recording import Device


class MockCamera(Device):
    """Hands out queued images one per ``grab()``; a ``None`` entry is a dropped frame.

    When the queue is empty ``grab()`` returns None, or the last image again when
    ``repeat_last`` is set (a static scene for a consistency check). Frames are stamped with
    the clock's time (or their sequence number when there is no clock).

    ``ready()`` returns ``ready`` (default True: a frame is always waiting); ``ready_results(
    [False, True])`` scripts what the next ``ready()`` calls return (a camera whose next frame
    has not come yet). ``grab()`` never waits, whatever ``ready()`` said.
    """

    def __init__(
        self,
        frames: Sequence[np.ndarray | None] = (),
        clock: Any = None,
        repeat_last: bool = False,
        ready: bool = True,
    ) -> None:
        super().__init__()
        self._queue: deque[np.ndarray | None] = deque()
        self.clock = clock
        self.repeat_last = repeat_last
        self.default_ready = ready
        self._ready_script: deque[bool] = deque()
        self._last: np.ndarray | None = None
        self._seq = 0
        self.push(*frames)

    def ready_results(self, results: Sequence[bool]) -> None:
        """What the next ``ready()`` calls return, in order (then ``default_ready``)."""
        self._ready_script.extend(bool(r) for r in results)

    def push(self, *frames: np.ndarray | None) -> None:
        """Queue more images (checked now: mono8, 2-D uint8)."""
        for img in frames:
            if img is not None:
                img = np.asarray(img)
                if img.dtype != np.uint8 or img.ndim != 2:
                    raise ValueError(f"MockCamera: frames must be 2-D uint8, got {img.dtype} {img.shape}")
            self._queue.append(img)

    @property
    def pending(self) -> int:
        return len(self._queue)

    def ready(self) -> bool:
        self._record("ready")
        return self._ready_script.popleft() if self._ready_script else self.default_ready

    def grab(self) -> Frame | None:
        self._record("grab")
        if self._queue:
            img = self._queue.popleft()
        elif self.repeat_last:
            img = self._last
        else:
            img = None
        if img is None:
            return None
        self._last = img
        self._seq += 1
        stamp = self.clock.now_s() if self.clock is not None else float(self._seq)
        return Frame(image=img.copy(), stamp_s=stamp, seq=self._seq)
