"""``trc graph``: a program's procedure call graph, as DOT or Mermaid.

The nodes are the program's tasks (the roots, each pointing at the procedure
it calls), its procedures (atomic ones marked, with the resource types their
parameters may bring and the parameters that bring them) and the relations
that guards use. Solid edges are procedure calls in rules (labelled with the
rules' numbers, from 1 as in traces), dotted ones the procedures a rule's
``start_task`` update starts, dashed ones lead to the relations a procedure's
guards (or ``or_while``/``commit_while`` conditions) call, and from a relation
to those its clauses call. Relations no procedure reaches are left out, as
are built-in relations, percepts, beliefs and type tests.

DOT renders with Graphviz (``trc graph P.tr | dot -Tsvg > p.svg``); Mermaid
renders where Markdown does (a fenced ``mermaid`` block on GitHub).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, field
from pathlib import Path

from trlang import ast
from trlang.checker import show_type
from trlang.symbols import PROC, REL, Symbols
from trlang.terms import format_term

Key = tuple[str, int]


@dataclass
class Node:
    id: str
    kind: str  # "task", "proc", "atomic" or "rel"
    lines: list[str]  # the label, line by line


@dataclass
class Edge:
    src: str
    dst: str
    kind: str  # "task", "call", "start" (start_task) or "uses" (a relation)
    rules: list[int] = field(default_factory=list)

    @property
    def label(self) -> str:
        if not self.rules:
            return "start_task" if self.kind == "start" else ""
        numbers = ", ".join(str(r) for r in self.rules)
        words = f"rule {numbers}" if len(self.rules) == 1 else f"rules {numbers}"
        return f"start_task, {words}" if self.kind == "start" else words


@dataclass
class CallGraph:
    name: str
    nodes: list[Node]
    edges: list[Edge]


def call_graph(
    tree: ast.Program,
    symbols: Symbols,
    tasks: list[tuple[str, object]] | None = None,
    relations: str = "all",
    name: str = "program",
) -> CallGraph:
    """The call graph of a checked program. ``tasks`` are its (name, ground
    call) pairs, for the labels (``Program.tasks``). ``relations``: ``"all"``
    (the relations the guards use, and those these call), ``"guards"`` (only
    those the guards call) or ``"none"``."""
    assert relations in ("all", "guards", "none"), relations
    nodes: list[Node] = []
    edges: dict[tuple[str, str, str], Edge] = {}
    procs: dict[Key, str] = {}
    for item in tree.items:
        if isinstance(item, ast.Proc):
            key = (item.name, len(item.params))
            procs[key] = f"p{len(procs) + 1}"
            nodes.append(_proc_node(procs[key], item, symbols))

    def edge(src: str, dst: str, kind: str, rule: int | None = None) -> None:
        e = edges.setdefault((src, dst, kind), Edge(src, dst, kind))
        if rule is not None and rule not in e.rules:
            e.rules.append(rule)

    calls = dict(tasks or [])
    task_nodes: list[Node] = []
    for item in tree.items:
        if isinstance(item, ast.TaskDecl):
            tid = f"t{len(task_nodes) + 1}"
            shown = format_term(calls[item.name]) if item.name in calls else _show(item.call)
            task_nodes.append(Node(tid, "task", [f"task {item.name}", shown]))
            dst = procs.get(_key(item.call))
            if dst is not None:
                edge(tid, dst, "task")
    nodes[:0] = task_nodes

    rel_order = [
        (sig.name, len(sig.arg_types))
        for item in tree.items
        if isinstance(item, ast.PredDecl) and item.kind == REL
        for sig in item.sigs
    ]
    rel_ids: dict[Key, str] = {}
    used: dict[str, list[Key]] = {}  # node id -> the relations it calls, in order
    for item in tree.items:
        if not isinstance(item, ast.Proc):
            continue
        src = procs[(item.name, len(item.params))]
        for number, rule in enumerate(item.rules, 1):
            if isinstance(rule.action, ast.ActionList):
                for call in rule.action.calls:
                    dst = procs.get(_key(call))
                    if dst is not None and _kind(symbols, call) == PROC:
                        edge(src, dst, "call", number)
            for update in rule.updates:
                if update.kind == "start_task" and len(update.args) == 2:
                    target = update.args[1]
                    if isinstance(target, ast.Atom | ast.Compound):
                        dst = procs.get(_key(target))
                        if dst is not None:
                            edge(src, dst, "start", number)
            if relations != "none":
                for guard in (rule.guard, rule.while_cond):
                    for key in _relations_of(guard, symbols):
                        if key not in used.setdefault(src, []):
                            used[src].append(key)
    if relations != "none":
        body_uses: dict[Key, list[Key]] = {}
        for item in tree.items:
            if relations != "all":
                break
            if isinstance(item, ast.Clause) and _kind(symbols, item.head) == REL:
                calls_of = body_uses.setdefault(_key(item.head), [])
                for key in _relations_of(item.body, symbols):
                    if key not in calls_of:
                        calls_of.append(key)
        reached: set[Key] = set()
        todo = [k for keys in used.values() for k in keys]
        while todo:
            key = todo.pop()
            if key not in reached:
                reached.add(key)
                todo += body_uses.get(key, [])
        for key in [k for k in rel_order if k in reached]:
            rel_ids[key] = f"r{len(rel_ids) + 1}"
            nodes.append(Node(rel_ids[key], "rel", [f"{key[0]}/{key[1]}"]))
        for key, rid in rel_ids.items():
            used[rid] = body_uses.get(key, [])
        for src, keys in used.items():
            for key in keys:
                if key in rel_ids:
                    edge(src, rel_ids[key], "uses")
    return CallGraph(name, nodes, list(edges.values()))


def _key(term: ast.Atom | ast.Compound) -> Key:
    if isinstance(term, ast.Atom):
        return (term.name, 0)
    return (term.functor, len(term.args))


def _kind(symbols: Symbols, term: ast.Atom | ast.Compound) -> str | None:
    sig = symbols.lookup(*_key(term))
    return sig.kind if sig is not None else None


def _relations_of(guard: ast.GuardNode | None, symbols: Symbols) -> list[Key]:
    """The declared relations a guard calls, in order, each once."""
    out: list[Key] = []

    def walk(g: ast.GuardNode | None) -> None:
        if isinstance(g, ast.CallGuard):
            if _kind(symbols, g.term) == REL and _key(g.term) not in out:
                out.append(_key(g.term))
        elif isinstance(g, ast.AndGuard):
            for part in g.parts:
                walk(part)
        elif isinstance(g, ast.NotGuard):
            walk(g.guard)
        elif isinstance(g, ast.ForallGuard):
            walk(g.cond)
            walk(g.then)

    walk(guard)
    return out


def _show(term: ast.TermNode) -> str:
    """A term of the source, as terms are printed."""
    if isinstance(term, ast.Var):
        return term.name
    if isinstance(term, ast.Atom):
        return format_term(term.name)
    if isinstance(term, ast.Num):
        return format_term(term.value)
    if isinstance(term, ast.Str):
        return '"' + term.value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(term, ast.ListTerm):
        items = ", ".join(_show(t) for t in term.items)
        tail = "" if term.tail is None else f" | {_show(term.tail)}"
        return f"[{items}{tail}]"
    return f"{format_term(term.functor)}({', '.join(_show(a) for a in term.args)})"


def _proc_node(nid: str, proc: ast.Proc, symbols: Symbols) -> Node:
    head = format_term(proc.name)
    if proc.params:
        head += f"({', '.join(p.name for p in proc.params)})"
    if not proc.atomic:
        return Node(nid, "proc", [head])
    holds: list[str] = []
    for res in symbols.resource_types:
        who = [p.name for p in proc.params if _may_hold(symbols, p.type, res)]
        if who:
            holds.append(f"{show_type(res)} ({', '.join(who)})")
    held = "holds " + ", ".join(holds) if holds else "holds no resource"
    return Node(nid, "atomic", [f"atomic {head}", held])


def _may_hold(symbols: Symbols, texpr: ast.TypeExpr, res: ast.TypeExpr) -> bool:
    """Whether a parameter of type ``texpr`` may bring a resource of type ``res``."""
    members = symbols.members(res)
    if members is not None:
        return any(symbols.has_type(m, texpr) for m in members)
    mine = symbols.members(texpr)
    if mine is not None:
        return any(symbols.has_type(m, res) for m in mine)
    return show_type(texpr) in (show_type(res), "term")


# ---------------------------------------------------------------- output


def to_dot(graph: CallGraph) -> str:
    def q(text: str) -> str:
        return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'

    shapes = {
        "task": 'shape=ellipse, style=filled, fillcolor="#fff2cc"',
        "proc": "shape=box, style=rounded",
        "atomic": 'shape=box, style="rounded,bold,filled", fillcolor="#fde2e2", peripheries=2',
        "rel": "shape=hexagon, style=dashed",
    }
    styles = {"task": "", "call": "", "start": "style=dotted", "uses": "style=dashed, color=gray40"}
    out = [
        f"digraph {q(graph.name)} {{",
        "    rankdir=LR;",
        '    node [fontname="Helvetica", fontsize=11];',
        '    edge [fontname="Helvetica", fontsize=9];',
    ]
    for n in graph.nodes:
        label = q("\n".join(n.lines)).replace("\n", "\\n")
        out.append(f"    {n.id} [label={label}, {shapes[n.kind]}];")
    for e in graph.edges:
        attrs = [a for a in (styles[e.kind], f"label={q(e.label)}" if e.label else "") if a]
        out.append(f"    {e.src} -> {e.dst}" + (f" [{', '.join(attrs)}];" if attrs else ";"))
    out.append("}")
    return "\n".join(out) + "\n"


def to_mermaid(graph: CallGraph) -> str:
    def q(text: str) -> str:
        for a, b in (("#", "#35;"), ('"', "#quot;"), ("<", "#lt;"), (">", "#gt;")):
            text = text.replace(a, b)
        return f'"{text}"'

    shapes = {"task": ("([", "])"), "proc": ("[", "]"), "atomic": ("[[", "]]"), "rel": ("{{", "}}")}
    out = ["flowchart LR"]
    for n in graph.nodes:
        start, end = shapes[n.kind]
        label = "<br/>".join(q(line)[1:-1] for line in n.lines)
        out.append(f'    {n.id}{start}"{label}"{end}')
    arrows = {"task": "-->", "call": "-->", "start": "-.->", "uses": "-.->"}
    for e in graph.edges:
        arrow = arrows[e.kind]
        label = f"|{q(e.label)}|" if e.label else ""
        out.append(f"    {e.src} {arrow}{label} {e.dst}")
    out.append("    classDef task fill:#fff2cc,stroke:#b59f3b")
    out.append("    classDef atomic fill:#fde2e2,stroke:#b03a2e,stroke-width:2px")
    out.append("    classDef rel stroke-dasharray:4 3")
    for kind in ("task", "atomic", "rel"):
        ids = [n.id for n in graph.nodes if n.kind == kind]
        if ids:
            out.append(f"    class {','.join(ids)} {kind}")
    return "\n".join(out) + "\n"


# ---------------------------------------------------------------- trc graph


def add_subcommand(sub: argparse._SubParsersAction) -> None:
    """``trc graph``'s arguments, on the ``trc`` parser's subcommands."""
    graph = sub.add_parser(
        "graph",
        help="draw the procedure call graph (DOT or Mermaid)",
        description="The procedure call graph of a program: its tasks, its procedures "
        "(atomic ones marked, with the resource types they hold), the calls in their "
        "rules (labelled with the rules' numbers) and the relations their guards use. "
        "Render DOT with Graphviz (trc graph P.tr | dot -Tsvg > p.svg), Mermaid in "
        "Markdown (a ```mermaid block).",
    )
    graph.add_argument("program", metavar="PROGRAM.tr", help="the TR program to draw")
    graph.add_argument(
        "--format",
        choices=["dot", "mermaid"],
        default="dot",
        help="Graphviz DOT (the default) or a Mermaid flowchart",
    )
    graph.add_argument(
        "-o", "--output", metavar="FILE", help="write the graph to FILE (default: standard output)"
    )
    graph.add_argument(
        "--relations",
        choices=["all", "guards", "none"],
        default="all",
        help="the relations the guards use and those they call (all, the default), only "
        "those the guards call (guards), or none",
    )
    graph.set_defaults(func=cmd_graph)


def cmd_graph(args: argparse.Namespace) -> int:
    from trlang.cli import load_or_report

    program = load_or_report(args.program)
    if program is None or program.tree is None:
        return 1
    graph = call_graph(
        program.tree,
        program.symbols,
        program.tasks,
        relations=args.relations,
        name=Path(args.program).stem,
    )
    text = to_mermaid(graph) if args.format == "mermaid" else to_dot(graph)
    if args.output:
        try:
            Path(args.output).write_text(text, encoding="utf-8")
        except OSError as e:
            print(f"trc graph: cannot write {args.output}: {e.strerror}", file=sys.stderr)
            return 2
    else:
        sys.stdout.write(text)
    return 0
