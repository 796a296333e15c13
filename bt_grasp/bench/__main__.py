"""python -m bt_grasp.bench NAME [...]"""

from __future__ import annotations

import argparse
import importlib
import sys

from bt_grasp.cli import stdout_gone

# Benchmark modules of this package.
BENCH_MODULES = (
    "serial",
    "sim",
    "ik",
    "plan",
    "silhouettes",
    "ceiling",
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
    except BrokenPipeError:  # `python -m bt_grasp.bench silhouettes | head`
        return stdout_gone()


if __name__ == "__main__":
    sys.exit(main())
