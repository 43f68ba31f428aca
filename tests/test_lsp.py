"""``trc lsp`` driven as an editor drives it: real JSON-RPC messages, framed
with ``Content-Length`` headers, over a subprocess's standard input and
output (initialize, initialized, textDocument/didOpen, didChange, hover,
definition, completion, documentSymbol, shutdown, exit), and the exact
answers. Then ``trc lsp`` without pygls, and the TextMate grammar of
``editors/vscode`` against the language's keywords and the Pygments lexer."""

from __future__ import annotations

import importlib.util
import json
import queue
import re
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

import pytest
from pygments.token import Error, Whitespace

from trlang.grammar.parser import KEYWORDS
from trlang.highlight import TRLexer

ROOT = Path(__file__).resolve().parent.parent
GRAMMAR = ROOT / "editors" / "vscode" / "syntaxes" / "tr.tmLanguage.json"
TIMEOUT = 10.0
#: the server needs pygls (the lsp extra, and in the test extra); the grammar does not
needs_pygls = pytest.mark.skipif(
    importlib.util.find_spec("pygls") is None, reason="pygls is not installed"
)

# Line numbers (0-based, as LSP counts) matter below: keep this text as it is.
SEEKER = """\
# a seeker
type dir = {left, centre, right}
percept see(dir), touching
action  move(num), turn(dir)
belief  seen(dir)
rel     ahead(dir)

ahead(centre)

atomic proc seek {
    touching          ~> move(4)
    see(D) & ahead(D) ~> move(2)
    see(D)            ~> turn(D) ++ log("\U0001f916 turning"), remember(sen(D))
    true              ~> trun(left)
}

proc face(D: dir) {
    see(D) ~> ()
    true   ~> turn(D)
}

task main = seek
"""
URI = "file:///work/seeker.tr"


class Client:
    """A minimal LSP client: requests wait for their response, notifications
    from the server are kept in arrival order."""

    def __init__(self) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "trlang.cli", "lsp"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            cwd=ROOT,
        )
        self.inbox: queue.Queue[dict[str, Any] | None] = queue.Queue()
        self.notifications: list[dict[str, Any]] = []
        self.next_id = 0
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        out = self.proc.stdout
        assert out is not None
        while True:
            headers: dict[str, str] = {}
            while True:
                line = out.readline()
                if not line:
                    self.inbox.put(None)
                    return
                line = line.strip()
                if not line:
                    break
                name, _, value = line.decode("ascii").partition(":")
                headers[name.strip().lower()] = value.strip()
            body = out.read(int(headers["content-length"]))
            self.inbox.put(json.loads(body))

    def send(self, message: dict[str, Any]) -> None:
        body = json.dumps({"jsonrpc": "2.0", **message}).encode("utf-8")
        stdin = self.proc.stdin
        assert stdin is not None
        stdin.write(b"Content-Length: %d\r\n\r\n" % len(body) + body)
        stdin.flush()

    def _next(self) -> dict[str, Any]:
        try:
            message = self.inbox.get(timeout=TIMEOUT)
        except queue.Empty:
            raise AssertionError("the server did not answer in time") from None
        if message is None:
            stderr = self.proc.stderr.read().decode() if self.proc.stderr else ""
            raise AssertionError(f"the server closed its output: {stderr}")
        if "method" in message and "id" in message:  # a request from the server
            self.send({"id": message["id"], "result": None})
        elif "method" in message:
            self.notifications.append(message)
        return message

    def request(self, method: str, params: Any) -> Any:
        self.next_id += 1
        self.send({"id": self.next_id, "method": method, "params": params})
        while True:
            message = self._next()
            if message.get("id") == self.next_id and "method" not in message:
                assert "error" not in message, message
                return message["result"]

    def notify(self, method: str, params: Any) -> None:
        self.send({"method": method, "params": params})

    def diagnostics(self, uri: str, version: int) -> list[dict[str, Any]]:
        """The diagnostics published for this version of the document."""
        while True:
            for note in self.notifications:
                params = note["params"]
                if note["method"] == "textDocument/publishDiagnostics" and (
                    params["uri"] == uri and params.get("version") == version
                ):
                    self.notifications.remove(note)
                    return params["diagnostics"]
            self._next()

    def initialize(self) -> dict[str, Any]:
        result = self.request(
            "initialize",
            {
                "processId": None,
                "rootUri": None,
                "capabilities": {
                    "textDocument": {
                        "hover": {"contentFormat": ["markdown", "plaintext"]},
                        "documentSymbol": {"hierarchicalDocumentSymbolSupport": True},
                    }
                },
            },
        )
        self.notify("initialized", {})
        return result

    def open(self, uri: str, text: str) -> list[dict[str, Any]]:
        doc = {"uri": uri, "languageId": "tr", "version": 1, "text": text}
        self.notify("textDocument/didOpen", {"textDocument": doc})
        return self.diagnostics(uri, 1)

    def close(self) -> int:
        if self.proc.poll() is None:
            assert self.request("shutdown", None) is None
            self.notify("exit", None)
        try:
            return self.proc.wait(timeout=TIMEOUT)
        finally:
            for stream in (self.proc.stdin, self.proc.stdout, self.proc.stderr):
                if stream is not None:
                    stream.close()


def at(line: int, character: int, uri: str = URI) -> dict[str, Any]:
    return {"textDocument": {"uri": uri}, "position": {"line": line, "character": character}}


def rng(line: int, start: int, end_line: int, end: int) -> dict[str, Any]:
    return {
        "start": {"line": line, "character": start},
        "end": {"line": end_line, "character": end},
    }


@pytest.fixture(scope="module")
def server():
    if importlib.util.find_spec("pygls") is None:
        pytest.skip("pygls is not installed")
    client = Client()
    capabilities = client.initialize()["capabilities"]
    assert capabilities["hoverProvider"] is True
    assert capabilities["definitionProvider"] is True
    assert capabilities["documentSymbolProvider"] is True
    assert "completionProvider" in capabilities
    assert capabilities["textDocumentSync"]["change"] == 2  # incremental
    client.diagnostics_on_open = client.open(URI, SEEKER)
    yield client
    client.close()


# ---------------------------------------------------------------- diagnostics


SEEK_WARNING = {
    "range": rng(9, 12, 9, 16),
    "severity": 2,
    "source": "trc",
    "message": "atomic procedure 'seek' has no parameter that can hold a resource: "
    "it acquires nothing, so no other task waits for it",
}


def test_the_checkers_errors_and_warnings_on_open(server):
    assert server.diagnostics_on_open == [
        {
            "range": rng(4, 8, 4, 12),
            "severity": 2,
            "source": "trc",
            "message": "belief 'seen' is declared but never used",
        },
        SEEK_WARNING,
        {
            # 'sen' is the 62nd to 65th character, but the robot before it is
            # two UTF-16 code units, LSP's default encoding
            "range": rng(12, 64, 12, 67),
            "severity": 1,
            "source": "trc",
            "message": "undeclared belief 'sen' (did you mean 'seen'?)",
        },
        {
            "range": rng(13, 25, 13, 29),
            "severity": 1,
            "source": "trc",
            "message": "undeclared action or procedure 'trun' (did you mean 'turn'?)",
        },
    ]


def test_diagnostics_follow_incremental_and_full_changes(server):
    uri = "file:///work/changing.tr"
    assert len(server.open(uri, SEEKER)) == 4

    def change(version: int, *changes: dict[str, Any]) -> list[dict[str, Any]]:
        doc = {"uri": uri, "version": version}
        server.notify("textDocument/didChange", {"textDocument": doc, "contentChanges": changes})
        return server.diagnostics(uri, version)

    # trun -> turn, then sen -> seen (a range in UTF-16 units, after the robot)
    assert len(change(2, {"range": rng(13, 25, 13, 29), "text": "turn"})) == 3
    assert change(3, {"range": rng(12, 64, 12, 67), "text": "seen"}) == [SEEK_WARNING]
    # the whole text, with a syntax error
    broken = SEEKER.replace("~> move(2)", "~> move(2).")
    assert change(4, {"text": broken}) == [
        {
            "range": rng(11, 32, 11, 33),
            "severity": 1,
            "source": "trc",
            "message": "unexpected '.': facts, clauses and rules have no terminator",
        }
    ]
    # hover still answers, from the last text that parsed
    assert server.request("textDocument/hover", at(21, 13, uri))["range"] == rng(21, 12, 21, 16)
    server.notify("textDocument/didClose", {"textDocument": {"uri": uri}})


# ---------------------------------------------------------------- hover


def hover_text(server: Client, line: int, character: int) -> str | None:
    result = server.request("textDocument/hover", at(line, character))
    if result is None:
        return None
    assert result["contents"]["kind"] == "markdown"
    return result["contents"]["value"]


def test_hover_on_a_procedure(server):
    result = server.request("textDocument/hover", at(21, 13))  # task main = s|eek
    assert result == {
        "contents": {
            "kind": "markdown",
            "value": "```tr\natomic proc seek\n```\nprocedure seek/0, atomic",
        },
        "range": rng(21, 12, 21, 16),
    }
    assert hover_text(server, 16, 6) == "```tr\nproc face(D: dir)\n```\nprocedure face/1"


def test_hover_on_declared_names(server):
    assert hover_text(server, 12, 26) == "```tr\naction turn(dir)\n```\nprimitive action turn/1"
    assert hover_text(server, 11, 4) == "```tr\npercept see(dir)\n```\npercept see/1"
    assert hover_text(server, 10, 6) == "```tr\npercept touching\n```\npercept touching/0"
    assert hover_text(server, 11, 15) == "```tr\nrel ahead(dir)\n```\nrelation ahead/1, 1 clause"
    assert hover_text(server, 4, 9) == "```tr\nbelief seen(dir)\n```\nbelief seen/1"
    assert hover_text(server, 1, 6) == (
        "```tr\ntype dir = {left, centre, right}\n```\ntype dir, 3 members"
    )
    assert hover_text(server, 3, 14) == "```tr\nnum\n```\nbuilt-in type"
    assert hover_text(server, 21, 6) == "```tr\ntask main = seek\n```\ntask main: runs seek/0"


def test_hover_on_constants_parameters_and_built_ins(server):
    assert hover_text(server, 7, 8) == "```tr\ncentre\n```\nconstant, a member of type dir"
    assert hover_text(server, 18, 19) == "```tr\nD: dir\n```\nparameter of procedure face/1"
    assert hover_text(server, 12, 37) == "```tr\nlog(Term)\n```\nupdate: report a term to the user"


def test_no_hover_where_no_name_is(server):
    assert hover_text(server, 0, 4) is None  # a comment
    assert hover_text(server, 10, 22) is None  # '~>'
    assert hover_text(server, 12, 8) is None  # a variable that is no parameter


# ---------------------------------------------------------------- definition


def definition(server: Client, line: int, character: int) -> list[dict[str, Any]] | None:
    return server.request("textDocument/definition", at(line, character))


def test_definition_of_procedures_and_declared_names(server):
    assert definition(server, 21, 14) == [{"uri": URI, "range": rng(9, 12, 9, 16)}]  # seek
    assert definition(server, 18, 16) == [{"uri": URI, "range": rng(3, 19, 3, 23)}]  # turn
    assert definition(server, 11, 6) == [{"uri": URI, "range": rng(2, 8, 2, 11)}]  # see
    assert definition(server, 16, 14) == [{"uri": URI, "range": rng(1, 5, 1, 8)}]  # dir
    assert definition(server, 7, 7) == [{"uri": URI, "range": rng(1, 18, 1, 24)}]  # centre
    assert definition(server, 18, 19) == [{"uri": URI, "range": rng(16, 10, 16, 11)}]  # D
    assert definition(server, 21, 6) == [{"uri": URI, "range": rng(21, 5, 21, 9)}]  # main


def test_definition_of_a_relation_is_its_declaration_then_its_clauses(server):
    assert definition(server, 11, 13) == [
        {"uri": URI, "range": rng(5, 8, 5, 13)},
        {"uri": URI, "range": rng(7, 0, 7, 5)},
    ]


def test_no_definition_of_an_undeclared_name(server):
    assert definition(server, 13, 26) is None  # trun
    assert definition(server, 0, 3) is None


# ---------------------------------------------------------------- completion


def test_completion_of_declared_names_keywords_and_built_ins(server):
    result = server.request("textDocument/completion", at(13, 25))
    assert result["isIncomplete"] is False
    items = result["items"]
    labels = {item["label"] for item in items}
    declared = {"see", "touching", "move", "turn", "seen", "ahead", "seek", "face"}
    assert declared | {"dir", "main", "left", "centre", "right"} <= labels
    assert KEYWORDS <= labels
    assert {"int", "num", "list", "member", "remember", "start_task", "sqrt"} <= labels
    by_label = {item["label"]: item for item in items if item["kind"] != 14}
    assert by_label["turn"] == {
        "label": "turn",
        "kind": 2,  # Method
        "detail": "action turn(dir)",
        "documentation": "primitive action turn/1",
    }
    assert by_label["seek"] == {
        "label": "seek",
        "kind": 3,  # Function
        "detail": "atomic proc seek",
        "documentation": "procedure seek/0, atomic",
    }
    assert by_label["dir"]["kind"] == 7  # Class
    assert by_label["centre"]["kind"] == 20  # EnumMember
    keyword = next(item for item in items if item["label"] == "or_while")
    assert keyword == {"label": "or_while", "kind": 14, "detail": "keyword"}


# ---------------------------------------------------------------- document symbols


def test_document_symbols(server):
    symbols = server.request("textDocument/documentSymbol", {"textDocument": {"uri": URI}})
    shown = [(s["name"], s["kind"], s["detail"], s["range"], s["selectionRange"]) for s in symbols]
    assert shown == [
        ("dir", 10, "type dir = {left, centre, right}", rng(1, 0, 1, 32), rng(1, 5, 1, 8)),
        ("see/1", 7, "percept see(dir)", rng(2, 8, 2, 16), rng(2, 8, 2, 11)),
        ("touching/0", 7, "percept touching", rng(2, 18, 2, 26), rng(2, 18, 2, 26)),
        ("move/1", 6, "action move(num)", rng(3, 8, 3, 17), rng(3, 8, 3, 12)),
        ("turn/1", 6, "action turn(dir)", rng(3, 19, 3, 28), rng(3, 19, 3, 23)),
        ("seen/1", 13, "belief seen(dir)", rng(4, 8, 4, 17), rng(4, 8, 4, 12)),
        ("ahead/1", 11, "rel ahead(dir)", rng(5, 8, 5, 18), rng(5, 8, 5, 13)),
        ("seek/0", 12, "atomic proc seek", rng(9, 0, 14, 1), rng(9, 12, 9, 16)),
        ("face/1", 12, "proc face(D: dir)", rng(16, 0, 19, 1), rng(16, 5, 16, 9)),
        ("main", 24, "task main = seek", rng(21, 0, 21, 16), rng(21, 5, 21, 9)),
    ]


# ---------------------------------------------------------------- the session's end


@needs_pygls
def test_shutdown_then_exit_ends_the_server():
    client = Client()
    assert client.initialize()["serverInfo"]["name"] == "trlang"
    assert client.close() == 0


def test_without_pygls_trc_lsp_says_what_to_install(monkeypatch, capsys):
    from trlang import cli

    for name in list(sys.modules):
        if name.split(".")[0] in ("pygls", "lsprotocol") or name == "trlang.lsp":
            monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "pygls", None)
    monkeypatch.setitem(sys.modules, "lsprotocol", None)
    assert cli.main(["lsp"]) == 2
    assert "pip install 'trlang[lsp]'" in capsys.readouterr().err


# ---------------------------------------------------------------- the TextMate grammar


def grammar() -> dict[str, Any]:
    return json.loads(GRAMMAR.read_text(encoding="utf-8"))


def test_the_textmate_grammar_is_json_and_names_the_languages_keywords():
    g = grammar()
    assert g["scopeName"] == "source.tr"
    assert "tr" in g["fileTypes"]
    words: set[str] = set()
    for pattern in g["patterns"]:
        re.compile(pattern["match"])  # (Oniguruma's syntax, as far as these use it, is Python's)
        scopes = [pattern.get("name", "")] + [
            c["name"] for c in pattern.get("captures", {}).values()
        ]
        if not any(s.startswith(("keyword", "storage", "constant.language")) for s in scopes):
            continue
        for alternatives in re.findall(r"\(\?:([a-z_|]+)\)|^([a-z_]+)\\b", pattern["match"]):
            words.update(w for part in alternatives for w in part.split("|") if w)
    assert words == KEYWORDS


#: the TextMate scopes of the grammar and the Pygments tokens of TRLexer they stand for
SCOPES = {
    "comment.line.number-sign.tr": "Token.Comment.Single",
    "storage.type.declaration.tr": "Token.Keyword.Declaration",
    "entity.name.function.tr": "Token.Name.Function",
    "entity.name.type.tr": "Token.Name.Class",
    "support.function.builtin.tr": "Token.Name.Builtin",
    "keyword.operator.word.tr": "Token.Operator.Word",
    "constant.language.true.tr": "Token.Keyword.Constant",
    "keyword.control.tr": "Token.Keyword",
    "support.type.builtin.tr": "Token.Keyword.Type",
    "constant.other.atom.tr": "Token.Name.Constant",
    "variable.other.tr": "Token.Name.Variable",
    "constant.numeric.float.tr": "Token.Literal.Number.Float",
    "constant.numeric.integer.tr": "Token.Literal.Number.Integer",
    "string.quoted.double.tr": "Token.Literal.String.Double",
    "keyword.operator.tr": "Token.Operator",
    "punctuation.tr": "Token.Punctuation",
    "invalid.illegal.tr": "Token.Error",
}


def textmate_tokens(text: str) -> list[str | None]:
    """Each character's token as a TextMate editor would colour ``text``:
    line by line, at each place the pattern whose match starts first (the
    earlier pattern on a tie), a capture's scope over the whole match's."""
    patterns = [(re.compile(p["match"]), p) for p in grammar()["patterns"]]
    out: list[str | None] = []
    for line in text.split("\n"):
        kinds: list[str | None] = [None] * len(line)
        pos = 0
        while pos < len(line):
            found = None
            for regex, pattern in patterns:
                m = regex.search(line, pos)
                if m is not None and m.end() > m.start():
                    if found is None or m.start() < found[0].start():
                        found = (m, pattern)
            if found is None:
                break
            m, pattern = found
            for i in range(m.start(), m.end()):
                kinds[i] = SCOPES[pattern["name"]] if "name" in pattern else None
            for group, capture in pattern.get("captures", {}).items():
                if m.group(int(group)) is not None:
                    for i in range(m.start(int(group)), m.end(int(group))):
                        kinds[i] = SCOPES[capture["name"]]
            pos = m.end()
        out.extend([*kinds, None])
    return out[:-1]


def pygments_tokens(text: str) -> list[str | None]:
    out: list[str | None] = []
    for _, token, value in TRLexer().get_tokens_unprocessed(text):
        kind = None if token is Whitespace else str(token)
        out.extend([kind] * len(value))
    return out


SHIPPED = sorted([*ROOT.glob("programs/*.tr"), *ROOT.glob("examples/*.tr")])


@pytest.mark.parametrize("text", [SEEKER, "x := 'unterminated\n\"bad ; 3.5e2 -1 A_b 'q'(1)"])
def test_the_textmate_grammar_colours_as_the_pygments_lexer_does(text):
    assert textmate_tokens(text) == pygments_tokens(text)
    assert str(Error) in SCOPES.values()


def test_the_textmate_grammar_colours_every_shipped_program_as_pygments_does():
    assert SHIPPED
    for path in SHIPPED:
        text = path.read_text(encoding="utf-8")
        tm, pg = textmate_tokens(text), pygments_tokens(text)
        assert len(tm) == len(pg) == len(text)
        diffs = [i for i, (a, b) in enumerate(zip(tm, pg, strict=True)) if a != b]
        assert not diffs, (path.name, text[diffs[0] : diffs[0] + 20], tm[diffs[0]], pg[diffs[0]])


def test_the_vscode_extension_names_its_grammar_and_language():
    root = GRAMMAR.parent.parent
    package = json.loads((root / "package.json").read_text(encoding="utf-8"))
    json.loads((root / "language-configuration.json").read_text(encoding="utf-8"))
    (language,) = package["contributes"]["languages"]
    (tm,) = package["contributes"]["grammars"]
    assert language["extensions"] == [".tr"]
    assert tm["language"] == language["id"] and tm["scopeName"] == grammar()["scopeName"]
    assert (root / tm["path"]).resolve() == GRAMMAR
    assert (root / language["configuration"]).is_file() and (root / package["main"]).is_file()
    assert package["contributes"]["configuration"]["properties"]["trlang.server.args"][
        "default"
    ] == ["lsp"]
