"""`rtaa lsp`: the language server of `.mission` files, on pygls.

It publishes exactly the diagnostics of ``rtaa check`` (code, range, message;
the hint in the diagnostic's ``data`` and as related information, so editors
show it) whenever a document opens or changes; hovers region names, state
variables and quantities; goes to the definition of, finds the references to,
and renames checkpoints and restricted regions; completes keywords, names,
variables, units and settings. Positions are converted between rtaa's
(1-based, characters, lines split at ``\\n`` only) and the protocol's
(0-based, in the negotiated encoding, UTF-16 by default).
"""

from __future__ import annotations

import re
from importlib.metadata import version

from lsprotocol import types as t
from pygls.exceptions import JsonRpcInvalidParams
from pygls.lsp.server import LanguageServer
from pygls.uris import to_fs_path

from rtaa.lsp.document import GOAL, Document
from rtaa.spec.ast import Span
from rtaa.spec.diagnostics import Diagnostic
from rtaa.spec.vocabulary import vocabulary

__all__ = ["MissionServer", "create_server", "serve"]

_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


class MissionServer(LanguageServer):
    """A pygls server that keeps one analysed `Document` per open URI."""

    def __init__(self) -> None:
        full = t.TextDocumentSyncKind.Full  # a .mission file is small: resend it whole
        super().__init__("rtaa", version("rtaa"), text_document_sync_kind=full)
        self.documents: dict[str, Document] = {}
        self.fallback_kinds: list[str] | None = None

    def analyse(self, uri: str) -> Document:
        """Check the document's current text (as ``rtaa check`` would the file)."""
        if self.fallback_kinds is None:
            from rtaa.fallback import FALLBACKS  # as `rtaa check` does; loaded on first use

            self.fallback_kinds = sorted(FALLBACKS)
        text = self.workspace.get_text_document(uri).source
        document = Document(text, to_fs_path(uri) or uri, self.fallback_kinds)
        self.documents[uri] = document
        return document

    def publish(self, uri: str, document: Document) -> None:
        """Send the document's diagnostics, replacing the previous ones."""
        items = [self.diagnostic(uri, document, d) for d in document.diagnostics]
        self.text_document_publish_diagnostics(t.PublishDiagnosticsParams(uri, items))

    def diagnostic(self, uri: str, document: Document, d: Diagnostic) -> t.Diagnostic:
        """One rtaa diagnostic in the protocol's terms."""
        where = self.range(document, d.span)
        severity = t.DiagnosticSeverity.Warning if d.code.startswith("W-") else (
            t.DiagnosticSeverity.Error)  # fmt: skip
        related = None
        if d.hint:
            related = [t.DiagnosticRelatedInformation(t.Location(uri, where), f"hint: {d.hint}")]
        return t.Diagnostic(where, d.message, severity=severity, code=d.code, source="rtaa",
                            data={"hint": d.hint}, related_information=related)  # fmt: skip

    def range(self, document: Document, span: Span) -> t.Range:
        """An rtaa span as a protocol range."""
        lines = document.text.split("\n")
        codec = self.workspace.position_codec

        def convert(line: int, column: int) -> t.Position:
            line0 = min(max(line - 1, 0), max(len(lines) - 1, 0))
            return codec.position_to_client_units(lines, t.Position(line0, column - 1))

        return t.Range(convert(span.line, span.column), convert(span.end_line, span.end_column))

    def place(self, uri: str, position: t.Position) -> tuple[Document, int, int]:
        """The document at `uri` and the protocol position as rtaa's line and column."""
        document = self.documents.get(uri) or self.analyse(uri)
        lines = document.text.split("\n")
        codec = self.workspace.position_codec
        client = t.Position(position.line, position.character)  # a copy: the codec clamps it
        server = codec.position_from_client_units(lines, client)
        return document, server.line + 1, server.character + 1


def create_server() -> MissionServer:
    """A server with every feature registered, not yet started."""
    server = MissionServer()

    @server.feature(t.TEXT_DOCUMENT_DID_OPEN)
    def did_open(ls: MissionServer, params: t.DidOpenTextDocumentParams) -> None:
        uri = params.text_document.uri
        ls.publish(uri, ls.analyse(uri))

    @server.feature(t.TEXT_DOCUMENT_DID_CHANGE)
    def did_change(ls: MissionServer, params: t.DidChangeTextDocumentParams) -> None:
        uri = params.text_document.uri
        ls.publish(uri, ls.analyse(uri))

    @server.feature(t.TEXT_DOCUMENT_DID_CLOSE)
    def did_close(ls: MissionServer, params: t.DidCloseTextDocumentParams) -> None:
        uri = params.text_document.uri
        ls.documents.pop(uri, None)
        ls.text_document_publish_diagnostics(t.PublishDiagnosticsParams(uri, []))

    @server.feature(t.TEXT_DOCUMENT_HOVER)
    def hover(ls: MissionServer, params: t.HoverParams) -> t.Hover | None:
        document, line, column = ls.place(params.text_document.uri, params.position)
        found = document.hover(line, column)
        if found is None:
            return None
        text, span = found
        return t.Hover(t.MarkupContent(t.MarkupKind.Markdown, text), ls.range(document, span))

    @server.feature(t.TEXT_DOCUMENT_DEFINITION)
    def definition(ls: MissionServer, params: t.DefinitionParams) -> t.Location | None:
        uri = params.text_document.uri
        document, line, column = ls.place(uri, params.position)
        symbol = document.symbol_at(line, column)
        if symbol is None:
            return None
        return t.Location(uri, ls.range(document, symbol.declaration))

    @server.feature(t.TEXT_DOCUMENT_REFERENCES)
    def references(ls: MissionServer, params: t.ReferenceParams) -> list[t.Location]:
        uri = params.text_document.uri
        document, line, column = ls.place(uri, params.position)
        symbol = document.symbol_at(line, column)
        if symbol is None:
            return []
        spans = symbol.spans if params.context.include_declaration else symbol.references
        return [t.Location(uri, ls.range(document, s)) for s in spans]

    @server.feature(t.TEXT_DOCUMENT_PREPARE_RENAME)
    def prepare_rename(ls: MissionServer, params: t.PrepareRenameParams) -> t.Range | None:
        document, line, column = ls.place(params.text_document.uri, params.position)
        symbol = document.symbol_at(line, column)
        if symbol is None or symbol.kind == GOAL:
            return None
        span = next(s for s in symbol.spans if s.line == line and s.column <= column)
        return ls.range(document, span)

    @server.feature(t.TEXT_DOCUMENT_RENAME, t.RenameOptions(prepare_provider=True))
    def rename(ls: MissionServer, params: t.RenameParams) -> t.WorkspaceEdit | None:
        uri = params.text_document.uri
        document, line, column = ls.place(uri, params.position)
        symbol = document.symbol_at(line, column)
        if symbol is None:
            return None
        new = params.new_name
        if symbol.kind == GOAL:
            raise JsonRpcInvalidParams("the goal has no name to rename")
        if not _NAME.fullmatch(new) or new in vocabulary().keywords:
            raise JsonRpcInvalidParams(f"{new!r} is not a name (a keyword, or not [A-Za-z_]...)")
        if new in document.symbols and new != symbol.name:
            raise JsonRpcInvalidParams(f"'{new}' already names a {document.symbols[new].kind}")
        edits = [t.TextEdit(ls.range(document, s), new) for s in symbol.spans]
        return t.WorkspaceEdit(changes={uri: edits})

    @server.feature(t.TEXT_DOCUMENT_COMPLETION)
    def completion(ls: MissionServer, params: t.CompletionParams) -> t.CompletionList:
        document = ls.documents.get(params.text_document.uri)
        return t.CompletionList(is_incomplete=False, items=completions(document))

    return server


def completions(document: Document | None) -> list[t.CompletionItem]:
    """Keywords, the document's region names, state variables, units and settings."""
    v = vocabulary()
    K = t.CompletionItemKind
    groups = [
        (sorted(v.keywords), K.Keyword, "keyword"),
        (sorted(document.symbols) if document else [], K.Reference, "region"),
        (sorted(v.variables), K.Variable, "state variable"),
        (sorted(v.units), K.Unit, "unit"),
        (sorted(v.settings), K.Property, "setting"),
    ]
    items = []
    for labels, kind, detail in groups:
        for label in labels:
            symbol = document.symbols.get(label) if document else None
            what = symbol.kind if symbol else detail
            items.append(t.CompletionItem(label, kind=kind, detail=what))
    return items


def serve() -> None:
    """Run the server on standard input and output until the client exits."""
    create_server().start_io()
