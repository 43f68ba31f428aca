"""``trc fmt``: every shipped program and thousands of generated ones format
to a text that parses to the same AST, keeps every comment and formats to
itself; specific layouts come out exactly as documented in trlang/fmt.py."""

from __future__ import annotations

import random
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from lark import Token

from tests.program_gen import generate
from trlang.errors import TRSyntaxError
from trlang.fmt import comments_of, format_source
from trlang.grammar.parser import _lark, parse_program

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = sorted(
    [
        *ROOT.glob("programs/*.tr"),
        *ROOT.glob("examples/**/*.tr"),
        *ROOT.glob("bench/programs/*.tr"),
    ]
)


def assert_formats_well(source: str) -> str:
    """The three properties: the same AST (spans aside), the same comments,
    idempotent. Returns the formatted text."""
    out = format_source(source)
    assert parse_program(out) == parse_program(source)
    assert comments_of(out) == comments_of(source)
    assert format_source(out) == out
    assert out == "" or out.endswith("\n") and not out.endswith("\n\n")
    assert all(line == line.rstrip() for line in out.splitlines())
    return out


# ---------------------------------------------------------------- shipped programs


def test_the_shipped_programs_are_found() -> None:
    assert len(SHIPPED) >= 10
    assert ROOT / "programs" / "towers.tr" in SHIPPED


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: str(p.relative_to(ROOT)))
def test_a_shipped_program_formats_well(path: Path) -> None:
    source = path.read_text(encoding="utf-8")
    assert_formats_well(source)
    assert comments_of(source)  # (every one of them has comments to keep)


@pytest.mark.parametrize("path", sorted(ROOT.glob("programs/*.tr")), ids=lambda p: p.name)
def test_the_programs_are_formatted(path: Path) -> None:
    """`trc fmt --check programs/` passes."""
    source = path.read_text(encoding="utf-8")
    assert format_source(source) == source


def test_every_comment_of_towers_is_kept_in_place() -> None:
    source = (ROOT / "programs" / "towers.tr").read_text(encoding="utf-8")
    out = format_source(source)
    for line in source.splitlines():
        if line.lstrip().startswith("#"):  # a comment line stays a comment line
            assert line.strip() in [o.strip() for o in out.splitlines()]
        elif "#" in line:  # an end-of-line comment stays at the end of its code
            code, comment = line.split("#", 1)
            last = code.split()[-1]
            assert any(o.endswith("#" + comment) and last in o for o in out.splitlines())


# ---------------------------------------------------------------- generated programs


def _perturb(source: str, rnd: random.Random) -> str:
    """The same program laid out at random: other white space between the
    tokens, and comments in between (never between a name and its '(')."""
    tokens: list[Token] = list(_lark().lex(source))
    out: list[str] = []
    pos = 0
    n = 0
    for k, tok in enumerate(tokens):
        start = tok.start_pos or 0
        gap = source[pos:start]
        prev = tokens[k - 1] if k else None
        if prev is not None and prev.type in ("FUNCTOR", "QFUNCTOR"):
            out.append(gap)
        else:
            choice = rnd.random()
            if choice < 0.15:
                n += 1
                gap = rnd.choice(["  ", " ", "", "\n"]) + f"# c{n} {rnd.random():.3f} #x \n"
                gap += rnd.choice(["", "\n", "  ", "\n\n\t"])
            elif choice < 0.35:
                gap = rnd.choice([" ", "\n", "\n\n", "  \t", "\n\n\n   ", " \n "])
            elif choice < 0.5 and gap == "":
                gap = " "
            if prev is not None and prev.type in ("ATOM", "QATOM") and tok.type == "LPAR":
                if "\n" not in gap:
                    gap += "\n"
            out.append(gap)
        out.append(str(tok))
        pos = tok.end_pos or 0
    out.append(source[pos:])
    if rnd.random() < 0.3:
        out.append("\n# the end\n")
    if rnd.random() < 0.3:
        out.insert(0, "# the start\n\n")
    return "".join(out)


@settings(max_examples=24, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 10**6), st.integers(0, 2**32))
def test_a_generated_program_formats_well(seed: int, layout: int) -> None:
    source = generate(seed, steps=120).source
    assert_formats_well(source)
    assert_formats_well(_perturb(source, random.Random(layout)))


# guards, terms and rules of every form, from the grammar (parsed, not checked)
_VARS = st.sampled_from(["X", "Y", "_", "_Arm", "Bs"])
_ATOMS = st.sampled_from(
    ["a", "left_table", "'Block A'", "'q('", "'it\\'s'", "'#'", "'true'", "''"]
)
_NUMBERS = st.sampled_from(["0", "3", "2.5", "1e-3", "1.50E+2", "007", "0.0001"])
_STRINGS = st.sampled_from(['"s"', '"a # b"', '"q\\"x"', '""', '"~> ++"'])


def _terms() -> st.SearchStrategy[str]:
    leaf = st.one_of(_VARS, _ATOMS, _NUMBERS, _STRINGS)

    def extend(t: st.SearchStrategy[str]) -> st.SearchStrategy[str]:
        args = st.lists(t, min_size=1, max_size=3).map(", ".join)
        return st.one_of(
            st.tuples(st.sampled_from(["f", "on", "'Q f'"]), args).map(lambda p: f"{p[0]}({p[1]})"),
            st.just("[]"),
            args.map(lambda a: f"[{a}]"),
            st.tuples(args, t).map(lambda p: f"[{p[0]} | {p[1]}]"),
            st.tuples(t, st.sampled_from(["+", "-", "*", "/", "//", "mod"]), t).map(
                lambda p: f"({p[0]} {p[1]} {p[2]})"
            ),
            st.tuples(t, st.sampled_from(["+", "-", "*"]), t).map(
                lambda p: f"{p[0]} {p[1]} {p[2]}"
            ),
            t.map(lambda x: f"-{x}" if not x.startswith("-") else f"- {x}"),
        )

    return st.recursive(leaf, extend, max_leaves=6)


_TERMS = _terms()
_CALLS = st.one_of(
    st.sampled_from(["p", "q", "'odd call'"]),
    st.tuples(st.sampled_from(["on", "f", "'Q f'"]), st.lists(_TERMS, min_size=1, max_size=3)).map(
        lambda p: f"{p[0]}({', '.join(p[1])})"
    ),
)
_OPS = st.sampled_from(["=", "\\=", "is", "<", ">", "=<", ">=", "=:=", "=\\="])


def _guards() -> st.SearchStrategy[str]:
    leaf = st.one_of(
        _CALLS,
        st.just("true"),
        st.tuples(_TERMS, _OPS, _TERMS).map(lambda p: f"{p[0]} {p[1]} {p[2]}"),
    )

    def extend(g: st.SearchStrategy[str]) -> st.SearchStrategy[str]:
        return st.one_of(
            st.lists(g, min_size=2, max_size=4).map(" & ".join),
            g.map(lambda x: f"not ({x})"),
            _CALLS.map(lambda c: f"not {c}"),
            st.tuples(g, g).map(lambda p: f"forall({p[0]} => {p[1]})"),
            g.map(lambda x: f"({x})"),
        )

    return st.recursive(leaf, extend, max_leaves=5)


_GUARDS = _guards()
_ACTIONS = st.one_of(
    st.just("()"),
    st.lists(_CALLS, min_size=1, max_size=3).map(", ".join),
    st.lists(
        st.tuples(
            st.lists(_CALLS, min_size=1, max_size=2).map(
                lambda cs: cs[0] if len(cs) == 1 else f"({', '.join(cs)})"
            ),
            _NUMBERS,
        ).map(lambda p: f"{p[0]} : {p[1]}"),
        min_size=1,
        max_size=3,
    ).map(lambda steps: f"[{', '.join(steps)}]"),
)
_UPDATES = st.lists(
    st.one_of(
        _CALLS.map(lambda c: f"remember({c})"),
        _CALLS.map(lambda c: f"forget({c})"),
        _TERMS.map(lambda t: f"log({t})"),
        st.just('start_task(t, p(1, "x"))'),
        st.just("kill_task(t)"),
    ),
    max_size=3,
)
_WHILE = st.one_of(
    st.just(""),
    _GUARDS.map(lambda g: f" or_while {g}"),
    _GUARDS.map(lambda g: f" commit_while {g}"),
    _NUMBERS.map(lambda t: f" min_time {t}"),
    st.tuples(st.sampled_from(["or_while", "commit_while"]), _NUMBERS).map(
        lambda p: f" {p[0]} min_time {p[1]}"
    ),
    st.tuples(_GUARDS, _NUMBERS).map(lambda p: f" commit_while {p[0]} min_time {p[1]}"),
)
_RULES = st.tuples(_GUARDS, _WHILE, _ACTIONS, _UPDATES).map(
    lambda p: f"{p[0]}{p[1]} ~> {p[2]}" + (f" ++ {', '.join(p[3])}" if p[3] else "")
)
_CLAUSES = st.tuples(_CALLS, _GUARDS).map(lambda p: f"{p[0]} <= {p[1]}")


@settings(max_examples=48, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.lists(_RULES, min_size=1, max_size=5),
    st.lists(_CLAUSES, max_size=3),
    st.integers(0, 2**32),
)
def test_rules_of_every_form_format_well(rules: list[str], clauses: list[str], layout: int) -> None:
    body = "\n".join(f"    {r}" for r in rules)
    source = (
        "type t = {a, 'B c'} | 0..3\n"
        "percept p, on(t, term)\n"
        "rel q\n"
        + "\n".join(clauses)
        + "\natomic proc p(X: t, Y: list(int)) {\n"
        + body
        + "\n}\ntask t = p(a, [1, -2])\n"
    )
    try:
        parse_program(source)
    except TRSyntaxError:  # (a combination the grammar rejects: not the formatter's affair)
        return
    assert_formats_well(source)
    assert_formats_well(_perturb(source, random.Random(layout)))


# ---------------------------------------------------------------- layouts


def fmt(text: str) -> str:
    return assert_formats_well(text)


def test_spacing_is_canonical() -> None:
    messy = (
        "type  lvl=  -3 .. 10\n"
        "type a={x,'Y z',w}|lvl\n"
        "percept p(a),q\n"
        "r([H|T])<=r(T)&H=x\n"
        "s(X) <= not(r([X]) & true) & forall( r([Z]) => Z\\=X ) &(  p(X) )\n"
        "s('q(') <= 3>-2 & X is -(2+1)* -1.50e-3 mod 4 & X =:= 1 & \"a#b\" \\= 'c'\n"
        "proc go( N:num , M : lvl) {\n"
        "  q commit_while p(_) min_time N ~>[ (go(1),beep):1 , stop:2.0,beep]++remember(m(1)),"
        'log("#")\n'
        "}\n"
        "task t=go(1,-2)\n"
    )
    assert fmt(messy) == (
        "type lvl = -3..10\n"
        "type a   = {x, 'Y z', w} | lvl\n"
        "percept p(a), q\n"
        "r([H | T]) <= r(T) & H = x\n"
        "s(X)       <= not (r([X]) & true) & forall(r([Z]) => Z \\= X) & (p(X))\n"
        "s('q(')    <= 3 > -2 & X is -(2 + 1) * -1.50e-3 mod 4 & X =:= 1 & \"a#b\" \\= 'c'\n"
        "proc go(N: num, M: lvl) {\n"
        "    q commit_while p(_) min_time N ~> [(go(1), beep) : 1, stop : 2.0, beep]\n"
        '        ++ remember(m(1)), log("#")\n'
        "}\n"
        "task t = go(1, -2)\n"
    )


def test_numbers_atoms_and_strings_are_kept_as_written() -> None:
    source = "f(1e-3, 1.50E+2, 007, -0.50, 'Block A', 'it\\'s', \"tab\\t# not a comment\")\n"
    assert fmt(source) == source


def test_the_arrows_of_a_procedure_line_up() -> None:
    source = "proc seek {\nholding ~> ()\n  see(centre)~>move(4)\n        true~>turn(left)\n}\n"
    assert fmt(source) == (
        "proc seek {\n"
        "    holding     ~> ()\n"
        "    see(centre) ~> move(4)\n"
        "    true        ~> turn(left)\n"
        "}\n"
    )


def test_the_while_parts_line_up_too() -> None:
    source = (
        "proc drive {\n"
        "    obstacle min_time 2 ~> reverse\n"
        "    battery(B) & B < 20 commit_while charging ~> dock\n"
        "    light(S) or_while light(_) ~> steer(S)\n"
        "    button or_while min_time 2 ~> ring\n"
        "    true ~> forward\n"
        "}\n"
    )
    assert fmt(source) == (
        "proc drive {\n"
        "    obstacle            min_time 2            ~> reverse\n"
        "    battery(B) & B < 20 commit_while charging ~> dock\n"
        "    light(S)            or_while light(_)     ~> steer(S)\n"
        "    button              or_while min_time 2   ~> ring\n"
        "    true                                      ~> forward\n"
        "}\n"
    )


def test_a_guard_too_long_to_line_up_has_its_arrow_on_the_next_line() -> None:
    long_guard = "on(X, Y) & on(Y, Z) & on(Z, W) & on(W, V) & not holding(_, _) & X \\= Y"
    source = f"proc p {{\n    true ~> ()\n    {long_guard} ~> go(X)\n    q ~> stop\n}}\n"
    assert fmt(source) == (
        f"proc p {{\n    true ~> ()\n    {long_guard}\n         ~> go(X)\n    q    ~> stop\n}}\n"
    )


def test_no_guard_short_enough_to_line_up_then_one_space() -> None:
    long_guard = "on(X, Y) & on(Y, Z) & on(Z, W) & on(W, V) & not holding(_, _) & X \\= Y"
    source = f"proc p {{\n    {long_guard} ~> go(X)\n}}\n"
    assert fmt(source) == source


def test_a_rule_too_long_for_a_line_breaks_before_an_and() -> None:
    parts = [f"on(block_{k}, place_{k})" for k in range(6)]
    source = "proc p {\n    " + " & ".join(parts) + " ~> go\n    true ~> ()\n}\n"
    assert fmt(source) == (
        "proc p {\n"
        "    on(block_0, place_0) & on(block_1, place_1) & on(block_2, place_2) & on(block_3, place_3)\n"
        "        & on(block_4, place_4) & on(block_5, place_5) ~> go\n"
        "    true                                              ~> ()\n"
        "}\n"
    )


def test_updates_too_long_for_the_line_go_on_the_next() -> None:
    source = (
        "proc gate {\n"
        "    count(N) & N >= 3 ~> ring\n"
        "    parcel(P) & not seen(P) & count(N) & M is N + 1\n"
        "                       ~> wait ++ remember(seen(P)), forget(count(_)), remember(count(M))\n"
        "}\n"
    )
    assert fmt(source) == (
        "proc gate {\n"
        "    count(N) & N >= 3                               ~> ring\n"
        "    parcel(P) & not seen(P) & count(N) & M is N + 1 ~> wait\n"
        "        ++ remember(seen(P)), forget(count(_)), remember(count(M))\n"
        "}\n"
    )


def test_a_long_commit_while_goes_on_a_line_of_its_own() -> None:
    source = (
        "proc unpile(Y: block) {\n"
        "    clear(Y) ~> ()\n"
        "    rests_on(Z, Y) & away(Z, T, A, P, F, D) commit_while holding(A, Z) & free(P)"
        " ~> move(A, Z, P, F, D)\n"
        "}\n"
    )
    assert fmt(source) == (
        "proc unpile(Y: block) {\n"
        "    clear(Y)                                 ~> ()\n"
        "    rests_on(Z, Y) & away(Z, T, A, P, F, D)\n"
        "        commit_while holding(A, Z) & free(P) ~> move(A, Z, P, F, D)\n"
        "}\n"
    )


def test_clauses_line_up_and_long_bodies_break_under_the_body() -> None:
    body = " & ".join(f"reaches(arm_{k}, table_{k})" for k in range(5))
    source = (
        "clear(B) <= not on(_, B)\n"
        "free(P) <= table(P)\n"
        f"far(X, Y) <= {body}\n"
        "a_head_that_is_long_enough(X, Y, Z, W) <= q(X)\n"
        "\n"
        "above(X, Y) <= on(X, Y)\n"
    )
    assert fmt(source) == (
        "clear(B)  <= not on(_, B)\n"
        "free(P)   <= table(P)\n"
        "far(X, Y) <= reaches(arm_0, table_0) & reaches(arm_1, table_1) & reaches(arm_2, table_2)\n"
        "             & reaches(arm_3, table_3) & reaches(arm_4, table_4)\n"
        "a_head_that_is_long_enough(X, Y, Z, W) <= q(X)\n"
        "\n"
        "above(X, Y) <= on(X, Y)\n"
    )


def test_runs_of_declarations_line_up() -> None:
    source = (
        "type arm = {left, right}\n"
        "type table = {t}\n"
        "percept on(block, place)\n"
        "belief lifted(block)\n"
        "action pickup(arm)\n"
        "rel clear(place)\n"
        "\n"
        "rel free(place)\n"
        "task first = user(arm1)\n"
        "task b = user(arm1)\n"
    )
    assert fmt(source) == (
        "type arm   = {left, right}\n"
        "type table = {t}\n"
        "percept on(block, place)\n"
        "belief  lifted(block)\n"
        "action  pickup(arm)\n"
        "rel     clear(place)\n"
        "\n"
        "rel free(place)\n"
        "task first = user(arm1)\n"
        "task b     = user(arm1)\n"
    )


def test_a_long_declaration_breaks_after_a_comma() -> None:
    members = ", ".join(f"member_{k}" for k in range(12))
    sigs = ", ".join(f"relation_{k}(place, block)" for k in range(4))
    assert fmt(f"type t = {{{members}}}\nrel {sigs}\n") == (
        "type t = {member_0, member_1, member_2, member_3, member_4, member_5, member_6, member_7, member_8,\n"
        "          member_9, member_10, member_11}\n"
        "rel relation_0(place, block), relation_1(place, block), relation_2(place, block),\n"
        "    relation_3(place, block)\n"
    )


def test_comments_stay_where_they_were() -> None:
    source = (
        "\n\n# the header\n\n"
        "percept p   # pq\n"
        "action go, stop # the actions\n"
        "\n\n\n"
        "# above the procedure\n"
        "proc drive {   # the head\n"
        "\n"
        "  # above the first rule\n"
        "  p ~> go # at the end\n"
        "\n\n"
        "  p &    # inside a guard\n"
        "      q  # after q\n"
        "      ~> stop\n"
        "  true ~> ()\n"
        "  # before the brace\n"
        "\n"
        "}   # after the brace\n"
        "# at the end\n\n\n"
    )
    assert fmt(source) == (
        "# the header\n"
        "\n"
        "percept p         # pq\n"
        "action  go, stop  # the actions\n"
        "\n"
        "# above the procedure\n"
        "proc drive {  # the head\n"
        "    # above the first rule\n"
        "    p    ~> go  # at the end\n"
        "\n"
        "    p &    # inside a guard\n"
        "        q  # after q\n"
        "         ~> stop\n"
        "    true ~> ()\n"
        "    # before the brace\n"
        "}  # after the brace\n"
        "# at the end\n"
    )


def test_empty_and_comment_only_programs() -> None:
    assert fmt("") == ""
    assert fmt("\n\n  \n") == ""
    assert (
        fmt("  # just a comment   \n\n\n# and another\n") == "# just a comment\n\n# and another\n"
    )
    assert fmt("proc idle {   }\n") == "proc idle {\n}\n"
    assert fmt("proc idle {\n# nothing yet\n}\n") == "proc idle {\n    # nothing yet\n}\n"


def test_a_byte_order_mark_and_crlf_line_ends_go() -> None:
    assert format_source("\ufeffpercept p\r\nproc x {\r\n  p ~> ()  # c \r\n}\r\n") == (
        "percept p\nproc x {\n    p ~> ()  # c\n}\n"
    )


def test_a_program_that_does_not_parse_is_an_error() -> None:
    with pytest.raises(TRSyntaxError):
        format_source("proc p {\n    p ~> go(\n}\n")


# ---------------------------------------------------------------- trc fmt


def trc(*args: str, stdin: str | None = None, cwd: Path | None = None):
    return subprocess.run(
        [sys.executable, "-m", "trlang.cli", *args],
        input=stdin,
        capture_output=True,
        text=True,
        cwd=cwd or ROOT,
    )


def test_trc_fmt_check_passes_on_the_programs() -> None:
    result = trc("fmt", "--check", "programs/")
    assert (result.returncode, result.stdout) == (0, ""), result.stderr


def test_trc_fmt_rewrites_in_place_and_check_lists_what_would_change(tmp_path: Path) -> None:
    messy, tidy = "percept p\nproc x {\np~>()\n}\n", "percept p\nproc x {\n    p ~> ()\n}\n"
    sub = tmp_path / "sub"
    sub.mkdir()
    (sub / "a.tr").write_text(messy)
    (tmp_path / "b.tr").write_text(tidy)
    (tmp_path / "notes.txt").write_text("not a program")

    result = trc("fmt", "--check", str(tmp_path))
    assert result.returncode == 1
    assert result.stdout == f"{sub / 'a.tr'}\n"
    assert (sub / "a.tr").read_text() == messy  # --check changes nothing

    result = trc("fmt", "--diff", str(sub / "a.tr"))
    assert result.returncode == 0
    assert "-p~>()\n+    p ~> ()\n" in result.stdout
    assert (sub / "a.tr").read_text() == messy

    result = trc("fmt", "--stdout", str(sub / "a.tr"))
    assert (result.returncode, result.stdout) == (0, tidy)

    result = trc("fmt", str(tmp_path))
    assert result.returncode == 0
    assert "reformatted" in result.stderr and str(sub / "a.tr") in result.stderr
    assert (sub / "a.tr").read_text() == tidy
    assert trc("fmt", "--check", str(tmp_path)).returncode == 0


def test_trc_fmt_reads_standard_input() -> None:
    result = trc("fmt", "-", stdin="percept   p\n")
    assert (result.returncode, result.stdout) == (0, "percept p\n")


def test_trc_fmt_reports_a_syntax_error_and_leaves_the_file(tmp_path: Path) -> None:
    bad = tmp_path / "bad.tr"
    bad.write_text("proc p {\n    p ~> go(\n}\n")
    result = trc("fmt", str(bad), str(tmp_path / "missing.tr"))
    assert result.returncode == 2
    assert f"{bad}:3:1: error:" in result.stderr
    assert "cannot read" in result.stderr and "missing.tr" in result.stderr
    assert bad.read_text() == "proc p {\n    p ~> go(\n}\n"
