"""The experiment's report: its summary beside the thesis's numbers and the project's targets.

Pure text from a summary (:func:`bt_grasp.experiment.summarise`); the command
(bt_grasp/cli/experiment.py) writes it as report.md beside summary.json.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping, Sequence
from typing import Any

from bt_grasp.experiment import TARGETS, thesis_reported


def _pct(r: float | None) -> str:
    return "n/a" if r is None else f"{100 * r:.0f}%"


def target_check(summary: dict[str, Any]) -> list[tuple[str, bool, str]]:
    """The targets (TARGETS) that apply to this run: (what, met, detail)."""
    out: list[tuple[str, bool, str]] = []
    run = summary["run"]
    methods = summary["methods"]
    novel = methods.get("novel")
    if novel is None:
        return out
    oset = run["object_set"]
    if oset in TARGETS and novel["overall"] is not None:
        t = TARGETS[oset]
        out.append(
            (
                f"novel >= {t:.0%} on the {oset} set",
                novel["overall"] >= t,
                f"{_pct(novel['overall'])} of {novel['trials']} trials",
            )
        )
    if oset == "complex" and "baseline" in methods and methods["baseline"]["overall"] is not None:
        b = methods["baseline"]["overall"]
        out.append(
            (
                "novel better than the baseline on the complex set",
                novel["overall"] is not None and novel["overall"] > b,
                f"{_pct(novel['overall'])} vs {_pct(b)}",
            )
        )
    return out


def _failure_lines(failures: Sequence[tuple[str, int, str]]) -> list[str]:
    groups = Counter(failures)
    return [
        f"- {obj}, area {area}: {n} x {cause}"
        for (obj, area, cause), n in sorted(groups.items(), key=lambda kv: (-kv[1], kv[0]))
    ]


def render_report(
    summary: dict[str, Any],
    failures: Mapping[str, Sequence[tuple[str, int, str]]],
    charts: Sequence[str] = (),
    notes: Sequence[str] = (),
) -> str:
    """The run's Markdown report: our rates beside the thesis's, per object and per area,
    failure causes, the targets and, for every failed trial, where and why."""
    run = summary["run"]
    methods = summary["methods"]
    lines = [f"# Grasping experiment: {run['object_set']} objects, {', '.join(run['methods'])}", ""]
    lines += [
        f"Simulated cell ({run.get('profile', 'ideal')} profile); objects {', '.join(run['objects'])}; areas "
        f"{', '.join(map(str, run['areas']))}; {run['trials_per_area']} trials per object and"
        f" area; seed {run['seed']}"
        + (f"; faults {run['faults']}" if run["faults"] else "")
        + (f"; gate: {run['gate']}" if run["gate"] else "; no stability gate")
        + ".",
        "",
    ]
    if run.get("command"):
        lines += ["Reproduce with:", "", f"    {run['command']}", ""]
    lines += [
        "## Success rates",
        "",
        "| method | overall (ours) | excluding IK (ours) | thesis overall | thesis excluding IK |",
        "|---|---|---|---|---|",
    ]
    comparable = run["object_set"] == "simple"
    for m, s in methods.items():
        th = thesis_reported(m)
        t_all = f"{_pct(th['overall'])} ({th['trials']})" if comparable else "-"
        t_no = f"{_pct(th['excluding_ik'])} ({th['trials_excluding_ik']})" if comparable else "-"
        lines.append(
            f"| {m} | {_pct(s['overall'])} ({s['trials']}) | {_pct(s['excluding_ik'])}"
            f" ({s['trials_excluding_ik']}) | {t_all} | {t_no} |"
        )
    lines.append("")
    lines.append(
        "Trials in brackets. "
        + (
            "The thesis's numbers are its comparative experiment on the same five simple objects "
            "(5.3: 5 objects x 4 areas x 5 trials) on the real cell."
            if comparable
            else "The thesis ran its comparative experiment on the simple set only; for the complex set it"
            " reports the banana: baseline 18%, novel about 90% (5.1)."
        )
    )
    lines.append("")
    for title, key in (("Per object", "per_object"), ("Per area", "per_area")):
        for suffix, label in (("", "overall"), ("_excluding_ik", "excluding IK errors")):
            cols = list(next(iter(methods.values()))[key + suffix])
            lines += [
                f"### {title}, {label}",
                "",
                "| method | " + " | ".join((f"area {c}" if key == "per_area" else c) for c in cols) + " |",
                "|---|" + "---|" * len(cols),
            ]
            for m, s in methods.items():
                lines.append(f"| {m} | " + " | ".join(_pct(s[key + suffix][c]) for c in cols) + " |")
            if key == "per_object" and suffix == "" and "banana" in cols:
                lines.append(
                    "| thesis | "
                    + " | ".join(
                        " / ".join(f"{m} {_pct(thesis_reported(m)['banana'])}" for m in methods)
                        if c == "banana"
                        else "-"
                        for c in cols
                    )
                    + " |"
                )
            lines.append("")
    lines += ["## Failures", ""]
    for m, s in methods.items():
        causes = ", ".join(f"{c} {n}" for c, n in s["failure_causes"].items()) or "none"
        lines += [
            f"**{m}**: {s['trials'] - s['successes']} failed trials ({causes});"
            f" {s['attempts']} attempts, {s['gate_refusals']} refused by the gate.",
            "",
        ]
        lines += _failure_lines(failures.get(m, ())) or ["- none"]
        lines.append("")
        if s.get("errors"):
            lines += [
                f"{len(s['errors'])} trial(s) ended with an error raised by the cell's"
                " software (counted above as cause other):",
                "",
            ]
            lines += [f"- {e}" for e in s["errors"]] + [""]
    checks = target_check(summary)
    if checks:
        lines += ["## Targets", ""]
        for what, met, detail in checks:
            lines.append(f"- {what}: {'met' if met else 'MISSED'} ({detail})")
        lines.append("")
    if "gate_effect" in summary:
        lines += ["## The stability gate's effect", ""]
        for m, g in summary["gate_effect"].items():
            lines.append(
                f"- {m}: of {g['attempts']} attempts ({g['failures']} failed), a gate at"
                f" {g['threshold']} would refuse {g['refused']}: {g['attempts_avoided']}"
                f" failed attempts avoided, {g['good_grasps_lost']} good grasps lost;"
                f" success of the attempts let through {_pct(g['success_rate_of_attempts_before'])}"
                f" -> {_pct(g['success_rate_of_attempts_after'])}."
            )
        lines.append("")
    if charts:
        lines += ["## Charts (thesis figures 43-46)", ""]
        lines += [f"![{c}]({c})" for c in charts]
        lines.append("")
    if notes:
        lines += ["## Notes", ""] + [f"- {n}" for n in notes] + [""]
    return "\n".join(lines)
