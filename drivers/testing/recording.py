"""What every mock shares: the call log (``.calls``), connect/disconnect, and the manual clock."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any


class Recorder:
    """``.calls`` bookkeeping shared by the mocks."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, tuple]] = []

    def _record(self, name: str, *args: Any) -> None:
        self.calls.append((name, args))

    def called(self, name: str) -> list[tuple]:
        """The argument tuples of every call of ``name``, in order."""
        return [args for n, args in self.calls if n == name]

    def call_names(self, *, skip: Iterable[str] = ("poll", "state", "ready")) -> list[str]:
        """The names of the calls in order, without the chatty polling ones by default."""
        skipped = set(skip)
        return [n for n, _ in self.calls if n not in skipped]


class Device(Recorder):
    """A recorder with the driver protocols' ``connect()``/``disconnect()``: both recorded,
    ``connected`` kept (the camera, the arm and the gripper mocks share them)."""

    def __init__(self) -> None:
        super().__init__()
        self.connected = False

    def connect(self) -> None:
        self._record("connect")
        self.connected = True

    def disconnect(self) -> None:
        self._record("disconnect")
        self.connected = False


# --------------------------------------------------------------------------- clock
class ManualClock(Recorder):
    """A clock that moves only when told: ``sleep(d)`` and ``advance(d)`` add d to ``now_s()``."""

    def __init__(self, start_s: float = 0.0) -> None:
        super().__init__()
        self._t = float(start_s)

    def now_s(self) -> float:
        return self._t

    def sleep(self, duration_s: float) -> None:
        self._record("sleep", duration_s)
        self._advance(duration_s)

    def advance(self, duration_s: float) -> None:
        """Like ``sleep`` (recorded as ``advance``): for tests that move time themselves."""
        self._record("advance", duration_s)
        self._advance(duration_s)

    def _advance(self, duration_s: float) -> None:
        if duration_s < 0:
            raise ValueError(f"ManualClock: cannot go back in time ({duration_s} s)")
        self._t += float(duration_s)
