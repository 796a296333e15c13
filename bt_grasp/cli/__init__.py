"""The ``bt-grasp`` command line.

Each sub-command lives in its own module of this package with two functions:
``add_parser(subparsers)`` registers it and ``run(args) -> int`` carries it out.
Errors the user can fix (a bad file, a bad argument, a config mistake) are
:class:`~bt_grasp.errors.BtGraspError`s: one line on stderr, exit 2, no traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
import threading

from bt_grasp import __version__
from bt_grasp.errors import BtGraspError

# Sub-command modules, in the order `bt-grasp --help` lists them.
COMMAND_MODULES = (
    "plan",
    "calibrate",
    "train",
    "experiment",
    "run",
    "tree",
    "replay",
    "view",
    "sim",
    "ik",
    "reach",
    "doctor",
)

EXIT_USAGE = 2
EXIT_INTERRUPTED = 130  # the shell's code for a command ended by SIGINT


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (it already exits 2)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="bt-grasp", description="Vision-guided pick-and-place cell orchestrator.")
    parser.add_argument("--version", action="version", version=f"bt-grasp {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name in COMMAND_MODULES:
        module = importlib.import_module(f"bt_grasp.cli.{name}")
        module.add_parser(sub)
    return parser


class _Interrupts:
    """SIGINT while a command runs: the first Ctrl-C raises KeyboardInterrupt (the runner stops
    the tree and the arm, the command writes what was done); later ones are held back, so that
    the stop and the cleanup are not themselves cut short (a second Ctrl-C inside ``halt()``
    would leave the arm moving, and one outside any handler would kill the process with the
    signal instead of exit 130)."""

    def __init__(self, exiting: bool = False) -> None:
        self.count = 0
        self.exiting = exiting  # the process ends when the command returns

    def __call__(self, signum: int, frame: object) -> None:
        self.count += 1
        if self.count == 1:
            raise KeyboardInterrupt

    def __enter__(self) -> _Interrupts:
        self.previous = signal.getsignal(signal.SIGINT)
        if threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGINT, self)
        return self

    def __exit__(self, *exc: object) -> None:
        if threading.current_thread() is threading.main_thread():
            # After a Ctrl-C in the console script the process is ending: one more during the
            # interpreter's teardown (MuJoCo's renderer, the drivers' threads) would kill it
            # with the signal (status -2) instead of exit 130, so SIGINT stays ignored. Called
            # in-process (the tests, a script), the caller's handler comes back whatever
            # happened: an ignored SIGINT would outlive the call.
            ignore = self.exiting and self.count
            signal.signal(signal.SIGINT, signal.SIG_IGN if ignore else self.previous)


def main(argv: list[str] | None = None, *, exiting: bool = False) -> int:
    """Run one command; its exit status. ``exiting``: the process ends when this returns
    (:func:`console_main`)."""
    with _Interrupts(exiting) as interrupts:
        try:
            parser = build_parser()
            try:
                args = parser.parse_args(argv)
            except SystemExit as exc:  # a bad argument (exit 2, one line), --help, --version
                return exc.code if isinstance(exc.code, int) else EXIT_USAGE
            return _run(args)
        except KeyboardInterrupt:
            # Before the command started (while the modules load) or after it ended.
            interrupts.count += 1
            return EXIT_INTERRUPTED


def _run(args: argparse.Namespace) -> int:
    try:
        return int(args.func(args) or 0)
    except BtGraspError as exc:
        print(f"bt-grasp {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"bt-grasp {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        return stdout_gone()


def stdout_gone() -> int:
    """The exit status after stdout went away (`bt-grasp reach --json | head`): not an error
    of ours. Points stdout at devnull so the interpreter's final flush does not raise a second
    time (also for ``python -m bt_grasp.bench``)."""
    os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 1


def console_main() -> None:
    """The ``bt-grasp`` console script, ``python -m bt_grasp`` and ``python -m bt_grasp.cli``."""
    sys.exit(main(exiting=True))


if __name__ == "__main__":
    console_main()
