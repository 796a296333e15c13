"""python -m bt_grasp.bench NAME [...]"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

# Benchmark modules of this package.
BENCH_MODULES = (
    "serial",
    "sim",
    "ik",
    "plan",
    "silhouettes",
    "tree",
    "motion",
    "view",
    "faults",
    "campaign",
    "cycle",
)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bt_grasp.bench")
    sub = parser.add_subparsers(dest="bench", metavar="NAME", required=True)
    for name in BENCH_MODULES:
        importlib.import_module(f"bt_grasp.bench.{name}").add_parser(sub)
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except BrokenPipeError:
        # stdout went away (`python -m bt_grasp.bench silhouettes | head`), as the CLI does:
        # stdout to devnull so the interpreter's final flush does not raise again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1


if __name__ == "__main__":
    sys.exit(main())
