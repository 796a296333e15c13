"""Benchmarks: ``python -m bt_grasp.bench NAME`` prints a table of measured figures.

Each benchmark is a module here with ``add_parser(subparsers)`` and ``run(args) -> int``.
Speed is never asserted in tests; it is measured here, with ratios against a baseline run in
the same process.
"""
