"""`rtaa lsp` driven in-process through its JSON-RPC protocol: diagnostics equal
`rtaa check --format json` for every golden file, hover, definition, references,
rename and completion.

The client writes JSON-RPC messages into the server's protocol object and reads
what the server writes back, with no transport in between; everything else is
the server as an editor would see it. Skipped without pygls (the optional extra
rtaa[lsp], which the dev extra installs).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from shared import ROOT
from typer.testing import CliRunner

pytest.importorskip("pygls", reason="pygls is not installed: pip install 'rtaa[lsp]'")

from pygls.uris import from_fs_path

from rtaa.cli import app
from rtaa.lsp.server import create_server

GOLDEN = sorted((ROOT / "tests" / "golden").glob("*.mission"))
TOUR = ROOT / "specs" / "tour.mission"


class Client:
    """An in-process LSP client of a fresh server."""

    def __init__(self) -> None:
        self.server = create_server()
        self.sent: list[dict[str, Any]] = []
        self.server.protocol.set_writer(self, include_headers=False)
        self.ids = 0
        self.request("initialize", {"processId": None, "rootUri": None, "capabilities": {}})
        self.notify("initialized", {})

    def write(self, data: bytes) -> None:  # the server's writer
        self.sent.append(json.loads(data))

    def _handle(self, message: dict[str, Any]) -> None:
        protocol = self.server.protocol
        protocol.handle_message(protocol.structure_message({"jsonrpc": "2.0", **message}))

    def notify(self, method: str, params: dict[str, Any]) -> None:
        self._handle({"method": method, "params": params})

    def request(self, method: str, params: dict[str, Any]) -> Any:
        self.ids += 1
        self._handle({"id": self.ids, "method": method, "params": params})
        (reply,) = [m for m in self.sent if m.get("id") == self.ids and "method" not in m]
        if "error" in reply:
            raise LookupError(reply["error"]["message"])
        return reply["result"]

    def open(self, path: Path, text: str | None = None) -> str:
        uri = from_fs_path(str(path))
        if text is None:  # bytes an editor cannot decode arrive as lone surrogates
            text = path.read_bytes().decode("utf-8", "surrogateescape")
        doc = {"uri": uri, "languageId": "mission", "version": 1, "text": text}
        self.notify("textDocument/didOpen", {"textDocument": doc})
        return uri

    def change(self, uri: str, text: str, version: int = 2) -> None:
        self.notify("textDocument/didChange", {
            "textDocument": {"uri": uri, "version": version},
            "contentChanges": [{"text": text}],
        })  # fmt: skip

    def diagnostics(self, uri: str) -> list[dict[str, Any]]:
        published = [m["params"] for m in self.sent
                     if m.get("method") == "textDocument/publishDiagnostics"
                     and m["params"]["uri"] == uri]  # fmt: skip
        return published[-1]["diagnostics"]

    def at(self, method: str, uri: str, line: int, character: int, **extra: Any) -> Any:
        place = {"textDocument": {"uri": uri}, "position": {"line": line, "character": character}}
        return self.request(method, {**place, **extra})


@pytest.fixture(scope="module")
def client() -> Client:
    return Client()


def _lsp_position(text: str, line: int, column: int) -> dict[str, int]:
    """rtaa's 1-based line and character column as a protocol position (UTF-16)."""
    lines = text.split("\n")
    if not 1 <= line <= len(lines):
        return {"line": line - 1, "character": column - 1}
    before = lines[line - 1][: column - 1]
    return {"line": line - 1, "character": len(before.encode("utf-16-le")) // 2}


def _check_json(path: Path) -> list[dict[str, Any]]:
    result = CliRunner().invoke(app, ["check", "--format", "json", str(path)])
    return json.loads(result.stdout)


@pytest.mark.parametrize("path", GOLDEN, ids=lambda p: p.name)
def test_diagnostics_equal_rtaa_check_for_every_golden_file(client, path):
    uri = client.open(path)
    text = path.read_bytes().decode("utf-8", "replace")
    expected = [
        {
            "code": d["code"],
            "severity": 1 if d["severity"] == "error" else 2,
            "range": {
                "start": _lsp_position(text, d["line"], d["column"]),
                "end": _lsp_position(text, d["end"]["line"], d["end"]["column"]),
            },
            "message": d["message"],
            "hint": d["hint"],
        }
        for d in _check_json(path)
    ]
    got = [
        {k: d[k] for k in ("code", "severity", "range", "message")} | {"hint": d["data"]["hint"]}
        for d in client.diagnostics(uri)
    ]
    assert got == expected
    assert expected, "every golden file has a finding"
    for d in client.diagnostics(uri):
        if d["data"]["hint"]:
            assert d["relatedInformation"][0]["message"] == f"hint: {d['data']['hint']}"


def test_diagnostics_follow_the_document_as_it_changes(client, tmp_path):
    path = tmp_path / "m.mission"
    good = TOUR.read_text()
    uri = client.open(path, good)
    assert client.diagnostics(uri) == []
    client.change(uri, good.replace("speed <= 26 m/s", "speed <= 26 km"))
    (d,) = client.diagnostics(uri)
    assert d["code"] == "E-UNIT" and d["range"]["start"]["line"] == 67
    client.change(uri, good, version=3)
    assert client.diagnostics(uri) == []
    client.notify("textDocument/didClose", {"textDocument": {"uri": uri}})
    assert client.diagnostics(uri) == []


def _position(text: str, needle: str, nth: int = 0, offset: int = 0) -> tuple[int, int]:
    """(line, character), 0-based, of the nth occurrence of `needle` plus `offset`."""
    index = -1
    for _ in range(nth + 1):
        index = text.index(needle, index + 1)
    index += offset
    line = text.count("\n", 0, index)
    return line, index - (text.rfind("\n", 0, index) + 1)


def test_hover_describes_atoms_variables_and_quantities(client):
    text = TOUR.read_text()
    uri = client.open(TOUR)
    hover = client.at("textDocument/hover", uri, *_position(text, "at A", 0, 3))
    assert "checkpoint A" in hover["contents"]["value"]
    assert "300 m ≤ position ≤ 360 m" in hover["contents"]["value"]
    hover = client.at("textDocument/hover", uri, *_position(text, "in R2", 0, 3))
    assert "restricted R2" in hover["contents"]["value"]
    hover = client.at("textDocument/hover", uri, *_position(text, "90 km/h", 0, 4))
    assert hover["contents"]["value"] == "`90 km/h`: speed, 25 m/s in SI"
    hover = client.at("textDocument/hover", uri, *_position(text, "1.2 min"))
    assert hover["contents"]["value"] == "`1.2 min`: time, 72 s in SI"
    hover = client.at("textDocument/hover", uri, *_position(text, "ttc < 2 s"))
    assert hover["contents"]["value"].startswith("**ttc**: the time-to-collision")
    assert client.at("textDocument/hover", uri, 0, 0) is None  # a comment


def test_definition_and_references_of_a_checkpoint(client):
    text = TOUR.read_text()
    uri = client.open(TOUR)
    declared = _position(text, "checkpoint A", 0, len("checkpoint "))
    location = client.at("textDocument/definition", uri, *_position(text, "at A before", 0, 3))
    assert location["uri"] == uri
    assert (location["range"]["start"]["line"], location["range"]["start"]["character"]) == declared
    everything = {"includeDeclaration": True}
    refs = client.at("textDocument/references", uri, *declared, context=everything)
    lines = sorted(r["range"]["start"]["line"] for r in refs)
    # declared, in `order`, in two rules, and as a fault target
    assert len(refs) == 5 and lines[0] == declared[0]


def test_rename_edits_every_occurrence_and_refuses_a_keyword_or_a_taken_name(client, tmp_path):
    text = TOUR.read_text()
    uri = client.open(tmp_path / "t.mission", text)
    where = _position(text, "target A", 0, len("target "))
    edit = client.at("textDocument/rename", uri, *where, newName="Alpha")
    edits = edit["changes"][uri]
    assert len(edits) == 5 and {e["newText"] for e in edits} == {"Alpha"}
    lines = text.split("\n")
    renamed = list(lines)
    backwards = sorted(edits, key=lambda e: (e["range"]["start"]["line"],
                                             -e["range"]["start"]["character"]))
    for e in backwards:  # right to left within a line, so earlier columns stay valid
        s, end = e["range"]["start"], e["range"]["end"]
        line = renamed[s["line"]]
        renamed[s["line"]] = line[: s["character"]] + e["newText"] + line[end["character"]:]
    client.change(uri, "\n".join(renamed))
    assert client.diagnostics(uri) == []  # the renamed mission still checks clean
    for bad in ("always", "B", "2x"):
        with pytest.raises(LookupError):
            client.at("textDocument/rename", uri, *where, newName=bad)
    goal = _position(text, "at goal", 0, 3)
    assert client.at("textDocument/prepareRename", uri, *goal) is None


def test_completion_offers_keywords_names_variables_and_units(client):
    uri = client.open(TOUR)
    result = client.at("textDocument/completion", uri, 10, 0)
    labels = {i["label"]: i.get("detail") for i in result["items"]}
    assert {"checkpoint", "whenever", "within", "road"} <= set(labels)
    assert labels["A"] == "checkpoint" and labels["R1"] == "restricted"
    assert {"speed", "ttc", "km/h", "m/s2", "speed_limit", "horizon"} <= set(labels)


def test_rtaa_lsp_without_pygls_says_how_to_install(monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_pygls(name: str, *args: Any, **kwargs: Any) -> Any:
        if name.startswith(("pygls", "rtaa.lsp.server")):
            raise ModuleNotFoundError(f"No module named {name!r}", name="pygls")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_pygls)
    result = CliRunner().invoke(app, ["lsp"])
    assert result.exit_code == 2
    assert "pip install 'rtaa[lsp]'" in result.stderr
