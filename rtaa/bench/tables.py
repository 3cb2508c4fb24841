"""A report's table, and how it is written: Markdown, CSV and LaTeX (booktabs).

A `Table` holds its cells as values, not text: an `Estimate` cell prints as
``0.44 [0.32, 0.50]`` or ``5.43 ± 1.21`` in Markdown and LaTeX, and becomes
three numeric columns (value, low, high) in the CSV, so a reader of the CSV
never parses a printed interval. Every table carries its notes: which interval
each column uses and over what n; all three formats print them.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from dataclasses import dataclass

from rtaa.bench.stats import EMPTY, Estimate
from rtaa.errors import ReportError, UnknownName

__all__ = ["Cell", "Column", "Table"]

Cell = str | int | float | Estimate | None
"""One cell: text, a count, a number, an estimate with its interval, or None (printed "—")."""


@dataclass(frozen=True)
class Column:
    """A column of a table."""

    name: str
    """The header."""
    digits: int = 2
    """Decimals of its numbers and estimates."""
    estimate: bool = False
    """Its cells are `Estimate`s (the CSV gives them value, low and high columns)."""


@dataclass(frozen=True)
class Table:
    """One of a report's tables, with its caption and notes."""

    name: str
    """The file stem (``baseline`` → ``baseline.md``, ``.csv``, ``.tex``)."""
    title: str
    """The caption."""
    columns: tuple[Column, ...]
    rows: tuple[tuple[Cell, ...], ...]
    notes: tuple[str, ...] = ()
    """Footnote lines: the intervals, the n, the definitions a reader needs."""

    def __post_init__(self) -> None:
        for i, row in enumerate(self.rows):
            if len(row) != len(self.columns):
                raise ReportError(f"table {self.name}: row {i} has {len(row)} cells, "
                                 f"found {len(self.columns)} columns")
            for column, cell in zip(self.columns, row, strict=True):
                if isinstance(cell, Estimate) and not column.estimate:
                    raise ReportError(f"table {self.name}: an estimate in the column "
                                     f"{column.name!r}, which is not an estimate column")

    def column(self, name: str) -> list[Cell]:
        """The cells of the column named `name`, top to bottom; `UnknownName` naming the columns."""
        names = [c.name for c in self.columns]
        if name not in names:
            raise UnknownName("column", name, names, f"in table {self.name}")
        i = names.index(name)
        return [row[i] for row in self.rows]

    def cell_text(self, row: int, column: int) -> str:
        """The printed text of one cell (as Markdown and LaTeX show it, unescaped)."""
        return _text(self.rows[row][column], self.columns[column].digits)

    def markdown(self) -> str:
        """The table as GitHub Markdown: caption, table, notes."""
        def line(cells: Sequence[str]) -> str:
            return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"

        out = [f"**{self.title}**", "", line([c.name for c in self.columns]),
               line(["---"] * len(self.columns))]
        out += [line([self.cell_text(r, c) for c in range(len(self.columns))])
                for r in range(len(self.rows))]
        if not self.rows:
            out.append(line(["(no rollouts)"] + [""] * (len(self.columns) - 1)))
        for note in self.notes:
            out += ["", note]
        return "\n".join(out) + "\n"

    def csv(self) -> str:
        """The table as CSV: an estimate column as ``name``, ``name lo``, ``name hi``
        (full precision, empty when there is no estimate); notes are left out."""
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        header: list[str] = []
        for column in self.columns:
            header += ([column.name, f"{column.name} lo", f"{column.name} hi"]
                       if column.estimate else [column.name])
        writer.writerow(header)
        for row in self.rows:
            out: list[str] = []
            for column, cell in zip(self.columns, row, strict=True):
                if column.estimate:
                    out += _csv_estimate(cell)
                else:
                    out.append("" if cell is None else _number(cell))
            writer.writerow(out)
        return buffer.getvalue()

    def latex(self) -> str:
        """The table as a LaTeX ``table`` float with booktabs rules, for ``\\input``."""
        spec = "".join("l" if not c.estimate and i < 3 else "c"
                       for i, c in enumerate(self.columns))
        env = "table*" if len(self.columns) > 7 else "table"  # the paper's wide tables span
        out = [rf"\begin{{{env}}}[t]", rf"\caption{{{_tex(self.title)}}}",
               rf"\label{{tab:bench-{self.name}}}", r"\centering", r"\begingroup",
               r"\scriptsize", rf"\begin{{tabular}}{{{spec}}}", r"\toprule",
               " & ".join(_tex(c.name) for c in self.columns) + r" \\", r"\midrule"]
        out += [" & ".join(_tex(self.cell_text(r, c)) for c in range(len(self.columns)))
                + r" \\" for r in range(len(self.rows))]
        if not self.rows:
            out.append(rf"\multicolumn{{{len(self.columns)}}}{{c}}{{(no rollouts)}} \\")
        out += [r"\bottomrule", r"\end{tabular}"]
        if self.notes:
            out += ["", r"\vspace{1mm}", r"\footnotesize", " \\\\\n".join(
                _tex(n) for n in self.notes)]
        out += [r"\endgroup", rf"\end{{{env}}}"]
        return "\n".join(out) + "\n"


def _text(cell: Cell, digits: int) -> str:
    if cell is None:
        return EMPTY
    if isinstance(cell, Estimate):
        return cell.text(digits)
    if isinstance(cell, float):
        return f"{cell:.{digits}f}"
    return str(cell)


def _number(cell: Cell) -> str:
    if isinstance(cell, float):
        return repr(cell)
    return str(cell)


def _csv_estimate(cell: Cell) -> list[str]:
    if cell is None:
        return ["", "", ""]
    if not isinstance(cell, Estimate):
        raise TypeError(f"an estimate column holds {cell!r}")
    if cell.value is None:
        return ["", "", ""]
    return [repr(cell.value), repr(cell.low), repr(cell.high)]


_TEX_SPECIAL = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#",
                "_": r"\_", "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}",
                "^": r"\textasciicircum{}"}
# The few non-ASCII characters the tables print, in plain LaTeX (no unicode package needed).
_TEX_UNICODE = {"±": r"$\pm$", "—": "---", "–": "--", "×": r"$\times$", "≤": r"$\leq$",
                "≥": r"$\geq$", "Σ": r"$\Sigma$", "√": r"$\surd$", "−": "$-$", "·": r"$\cdot$",
                "∩": r"$\cap$"}


def _tex(text: str) -> str:
    out = "".join(_TEX_SPECIAL.get(ch, ch) for ch in text)
    return "".join(_TEX_UNICODE.get(ch, ch) for ch in out)
