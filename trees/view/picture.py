"""Tree pictures through graphviz ``dot``: the ``bt-grasp tree`` svg / png / dot and the web
view's layout.

The DOT source is written here rather than by ``py_trees.display.dot_tree``, whose graph is
named "pastafarianism", marks repeated names with asterisks (it keys nodes by name) and prefixes
composites with a glyph (U+24C2) that common fonts such as DejaVu Sans lack. Here a node's DOT
id is its number in the node table, its label is its name, and every label is drawn in DejaVu
Sans with characters that font has.

Shapes and colours are py_trees' (sequence: orange box, selector: cyan octagon, decorator:
white ellipse, behaviour: grey ellipse, parallel: gold parallelogram); a composite without
memory has a double border. The tree is laid out top-down; the children of a wide composite
are staggered over ``STAGGER_RANKS`` rows (what graphviz's ``unflatten -l`` does), and a panel
wider than ``PANEL_LEAVES`` leaves is wrapped, so that the tree fits a page. ``depth`` folds
every subtree below that depth into its top node, labelled with the number of nodes it hides.
"""

from __future__ import annotations

import subprocess
from collections.abc import Sequence
from pathlib import Path

from bt_grasp.errors import InputError
from bt_grasp.outputs import write_bytes_atomic
from bt_grasp.trees.view.nodes import KIND_MEANINGS, KIND_SYMBOLS, NodeInfo, subtree_size

PICTURE_FORMATS = ("dot", "svg", "png")
FONT = "DejaVu Sans"
STAGGER_MIN_CHILDREN = 4  # composites with more children than this are staggered
STAGGER_RANKS = 2
PANEL_LEAVES = 11  # a panel wider than this many leaves is wrapped: subtrees go to panels of their own
PANEL_COLUMNS = 2
_STYLE = {  # kind -> (shape, fill colour): py_trees' dot_tree colours
    "sequence": ("box", "orange"),
    "selector": ("octagon", "cyan"),
    "parallel": ("parallelogram", "gold"),
    "decorator": ("ellipse", "ghostwhite"),
    "behaviour": ("ellipse", "gray85"),
}


def _quote(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def _html(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;").replace('"', "&quot;")


def dot_source(
    nodes: Sequence[NodeInfo],
    title: str | None = None,
    depth: int | None = None,
    legend: bool = True,
    for_web: bool = False,
    panel_leaves: int | None = PANEL_LEAVES,
    columns: int = PANEL_COLUMNS,
) -> str:
    """The DOT text of the tree (see the module docstring); ``panel_leaves`` None: one panel."""
    visible = {n.id for n in nodes if depth is None or n.depth <= depth}
    roots = _panel_roots(nodes, visible, panel_leaves) if panel_leaves else [0]
    panel_of = _panel_membership(nodes, visible, roots)
    lines = [
        f"digraph {_quote(nodes[0].name)} {{",
        f'  graph [rankdir=TB, ordering=out, nodesep=0.12, ranksep=0.3, fontname="{FONT}", '
        f'bgcolor="{"transparent" if for_web else "white"}", pack=true, packmode="array_u{columns}"'
        + ("" if for_web else ", pad=0.2")
        + "];",
        f'  node [fontname="{FONT}", fontsize=11, style=filled, margin="0.06,0.03", height=0.3];',
        '  edge [arrowhead=none, color="gray40"];',
    ]
    if title:
        lines.append(f"  label={_quote(title)}; labelloc=t; fontsize=16;")
    number = {r: k + 1 for k, r in enumerate(roots)}
    for k, r in enumerate(roots):
        members = [n for n in nodes if panel_of.get(n.id) == r]
        parent = nodes[r].parent
        where = f", in {nodes[parent].name}" if parent is not None else ""
        lines.append(f"  subgraph cluster_{r} {{")
        if len(roots) > 1:
            lines.append(
                f'    label={_quote(f"({number[r]}) {nodes[r].name}{where}")}; fontsize=12; color="gray60"; '
                'style="rounded"; labeljust=l;'
            )
        else:
            lines.append("    peripheries=0;")
        for n in members:
            lines.append(
                "    " + _node_statement(nodes, n, depth, for_web, sortv=k + 1 if n.id == r else None)
            )
        for n in members:
            for c in n.children:
                if c not in visible:
                    continue
                target = f"p{c}" if c in number else f"n{c}"
                if c in number:
                    label = f"{nodes[c].name}\n[see ({number[c]})]"
                    ref = f', id="ref-{c}", class="bt-ref"' if for_web else ""
                    lines.append(
                        f'    p{c} [label="{_quote(label)[1:-1]}", shape=note, fillcolor="white"{ref}];'
                    )
                stagger = len(n.children) > STAGGER_MIN_CHILDREN
                k_child = n.children.index(c)
                extra = (
                    f" [minlen={1 + k_child % STAGGER_RANKS}]" if stagger and k_child % STAGGER_RANKS else ""
                )
                edge_id = f' [id="edge-{c}"]' if for_web else ""
                lines.append(f"    n{n.id} -> {target}{extra}{edge_id};")
        lines.append("  }")
    if legend:
        lines += _legend(nodes)
    lines.append("}")
    return "\n".join(lines) + "\n"


def _node_statement(
    nodes: Sequence[NodeInfo], n: NodeInfo, depth: int | None, for_web: bool, sortv: int | None
) -> str:
    shape, fill = _STYLE[n.kind]
    folded = subtree_size(nodes, n.id) if depth is not None and n.depth == depth and n.children else 0
    label = n.name + (f"\n[+{folded} nodes]" if folded else "")
    attrs = [f"label={_quote(label)}", f"shape={shape}", f'fillcolor="{fill}"']
    if n.kind in ("sequence", "selector") and not n.memory:
        attrs.append("peripheries=2")
    if folded:
        attrs.append('style="filled,dashed"')
    if sortv is not None:
        attrs.append(f"sortv={sortv}")
    if for_web:
        attrs += [f'id="node-{n.id}"', f'class="bt-node kind-{n.kind}"', f"tooltip={_quote(n.name)}"]
    return f"n{n.id} [{', '.join(attrs)}];"


def _leaves(nodes: Sequence[NodeInfo], i: int, visible: set[int], cut: set[int]) -> int:
    """Leaves of ``i``'s subtree as drawn: a detached subtree counts as one."""
    kids = [c for c in nodes[i].children if c in visible]
    if not kids:
        return 1
    return sum(1 if c in cut else _leaves(nodes, c, visible, cut) for c in kids)


def _panel_roots(nodes: Sequence[NodeInfo], visible: set[int], max_leaves: int) -> list[int]:
    """Roots of the panels (the tree's root first): subtrees are detached, the largest one that
    fits a panel first, until every panel has at most ``max_leaves`` leaves."""
    cut: set[int] = set()
    queue = [0]
    while queue:
        top = queue.pop(0)
        while _leaves(nodes, top, visible, cut) > max_leaves:
            inside = [i for i in _panel_nodes(nodes, top, visible, cut) if i != top and nodes[i].children]
            if not inside:
                break
            sizes = {i: _leaves(nodes, i, visible, cut) for i in inside}
            fitting = [i for i in inside if sizes[i] <= max_leaves and sizes[i] > 1]
            pick = max(fitting, key=lambda i: sizes[i]) if fitting else min(inside, key=lambda i: sizes[i])
            if sizes[pick] <= 1:
                break
            cut.add(pick)
            queue.append(pick)
    return [0] + sorted(cut)


def _panel_nodes(nodes: Sequence[NodeInfo], top: int, visible: set[int], cut: set[int]) -> list[int]:
    out = [top]
    for c in nodes[top].children:
        if c in visible and c not in cut:
            out += _panel_nodes(nodes, c, visible, cut)
    return out


def _panel_membership(nodes: Sequence[NodeInfo], visible: set[int], roots: list[int]) -> dict[int, int]:
    cut = set(roots[1:])
    return {i: r for r in roots for i in _panel_nodes(nodes, r, visible, cut)}


def _legend(nodes: Sequence[NodeInfo]) -> list[str]:
    """A table beside the root: each kind used in the tree, its shape's colour, its text symbol."""
    used = []
    for n in nodes:
        key = (n.kind, n.memory)
        if key not in used:
            used.append(key)
    order = list(KIND_SYMBOLS)
    rows = []
    for key in sorted(used, key=order.index):
        kind, memory = key
        fill = _STYLE[kind][1]
        border = ' border="3" style="rounded"' if kind in ("sequence", "selector") and not memory else ""
        rows.append(
            f'<tr><td bgcolor="{fill}"{border}>{_html(KIND_SYMBOLS[key])}</td>'
            f'<td align="left">{_html(KIND_MEANINGS[key])}</td></tr>'
        )
    table = (
        '<<table border="0" cellborder="1" cellspacing="0" cellpadding="3">'
        '<tr><td colspan="2"><b>Legend</b> (double border: re-checked every tick)</td></tr>'
        + "".join(rows)
        + "</table>>"
    )
    return [f'  legend [shape=plaintext, style="", fontsize=10, sortv=0, label={table}];']


def render_dot(source: str, fmt: str) -> bytes:
    """``dot -T<fmt>`` of the source; a missing graphviz is one clear line."""
    try:
        proc = subprocess.run(
            ["dot", f"-T{fmt}"], input=source.encode("utf-8"), capture_output=True, check=False
        )
    except FileNotFoundError:
        raise InputError(
            "graphviz 'dot' is not installed (apt-get install graphviz): use --format dot, ascii or unicode"
        ) from None
    if proc.returncode != 0:
        raise RuntimeError(f"dot -T{fmt} failed: {proc.stderr.decode(errors='replace').strip()}")
    return proc.stdout


def write_picture(
    nodes: Sequence[NodeInfo], fmt: str, out: str | Path, depth: int | None = None, title: str | None = None
) -> Path:
    """The tree as dot source, svg or png (the last two drawn by graphviz ``dot``)."""
    if fmt not in PICTURE_FORMATS:
        raise InputError(f"format: '{fmt}' is not a picture format ({', '.join(PICTURE_FORMATS)})")
    source = dot_source(nodes, title=title, depth=depth)
    out = Path(out)
    data = source.encode("utf-8") if fmt == "dot" else render_dot(source, fmt)
    write_bytes_atomic(out, data, "--out")
    return out


def web_svg(nodes: Sequence[NodeInfo]) -> str:
    """The web view's layout, once per page: every node a ``<g id="node-N">``, no legend (the page
    has its own)."""
    return render_dot(dot_source(nodes, legend=False, for_web=True), "svg").decode("utf-8")
