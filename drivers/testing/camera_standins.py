"""Stand-ins for the one object of OpenCV and of harvesters that talks to a live camera, whose
reads the test paces: the camera drivers' background reader (drivers/real/frame_reader.py) then
runs on the real library, and nothing in a test depends on how fast a thread gets anywhere.

* :class:`Feed`: what the device hands out, one item a read, when the test says so. A read
  blocks until an item is delivered or, once the feed is closed, comes back at once with nothing
  (a stream that ended). ``wait_reads(n)`` returns once the reader has begun its n-th read, by
  when it has handed over what the read before returned; ``reader`` is the thread that reads.
* :class:`LiveCapture`: ``cv2.VideoCapture`` on a live device (a ``capture_factory``).
* :class:`PacedAcquirer`: harvesters' ``ImageAcquirer`` around a real one (an
  ``acquirer_factory``): a fetch hands out the real acquirer's next buffer.

Each offers only names the real class has (tests/test_camera_drivers.py checks by
introspection); the test's hooks are the feed's.
"""

from __future__ import annotations

import threading
from collections import deque
from typing import Any

# How long a stand-in's read, or a test's wait on the reader, waits at most: a bound against a
# test that hangs, far beyond what any step takes (nothing is timed).
WAIT_S = 5.0


class Feed:
    """The items a paced device's reads hand out (see the module docstring)."""

    CLOSED = object()  # what a read of a closed, empty feed gets

    def __init__(self, *items: Any) -> None:
        self._cond = threading.Condition()
        self._items: deque[Any] = deque(items)
        self.closed = False
        self.reads = 0
        self.reader: threading.Thread | None = None

    def deliver(self, *items: Any) -> None:
        with self._cond:
            self._items.extend(items)
            self._cond.notify_all()

    def close(self) -> None:
        with self._cond:
            self.closed = True
            self._cond.notify_all()

    def next(self) -> Any:
        """One read's item (the device's side): waits for the test, at most WAIT_S."""
        with self._cond:
            self.reads += 1
            self.reader = threading.current_thread()
            self._cond.notify_all()
            self._cond.wait_for(lambda: bool(self._items) or self.closed, WAIT_S)
            return self._items.popleft() if self._items else Feed.CLOSED

    def wait_reads(self, n: int) -> None:
        with self._cond:
            if not self._cond.wait_for(lambda: self.reads >= n, WAIT_S):
                raise AssertionError(f"the reader began {self.reads} reads, not {n}, in {WAIT_S} s")


class LiveCapture:
    """``cv2.VideoCapture`` on a live device: a read waits for the feed, then returns its image
    (a frame), fails for None (``(False, None)``, a device timeout) or raises an exception."""

    def __init__(self, source: Any, feed: Feed) -> None:
        self._source, self._feed = source, feed
        self._props: dict[int, float] = {}
        self._released = False

    def isOpened(self) -> bool:  # noqa: N802 - OpenCV's name
        return True

    def set(self, prop: int, value: float) -> bool:
        self._props[prop] = value
        return True

    def read(self) -> tuple[bool, Any]:
        item = self._feed.next()
        if isinstance(item, BaseException):
            raise item
        if item is None or item is Feed.CLOSED:
            return False, None
        return True, item

    def release(self) -> None:
        self._released = True


class PacedAcquirer:
    """harvesters' ``ImageAcquirer`` around a real one (its node maps, start, stop and destroy):
    a fetch waits for the feed, then hands out the real acquirer's next buffer ("frame"), times
    out (None) or raises an exception."""

    def __init__(self, ia: Any, feed: Feed) -> None:
        self._ia, self._feed = ia, feed
        self.remote_device, self.data_streams = ia.remote_device, ia.data_streams

    def start(self) -> None:
        self._ia.start()

    def try_fetch(self, timeout: float = 0.0) -> Any:
        item = self._feed.next()
        if isinstance(item, BaseException):
            raise item
        if item is None or item is Feed.CLOSED:
            return None
        return self._ia.try_fetch(timeout=WAIT_S)

    def stop(self) -> None:
        self._ia.stop()

    def destroy(self) -> None:
        self._ia.destroy()
