"""The report: Markdown and HTML from the steps' blocks, and what
:func:`~cruise_smc.reproduce.reproduce` returns or raises."""

from __future__ import annotations

import html
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .base import FigureRef, Step, StepResult, Table

if TYPE_CHECKING:
    pass


# -- the report ---------------------------------------------------------------------------
def _cell(text: str) -> str:
    """A Markdown table cell: a literal ``|`` (as in ``|x1|``) escaped."""
    return text.replace("|", "\\|")


def engines_header(steps: Sequence[Step]) -> str:
    """The report's sentence naming the engine of each step: ``Engines: E1 for key1, key2;
    E2 for key3.`` (engines in order of first use)."""
    by_engine: dict[str, list[str]] = {}
    for step in steps:
        by_engine.setdefault(step.engine, []).append(step.key)
    parts = [f"{engine} for {', '.join(keys)}" for engine, keys in by_engine.items()]
    return "Engines: " + "; ".join(parts) + "."


def _markdown(results: Sequence[StepResult], engines: Sequence[str], header: str) -> str:
    out = ["# cruise_smc: the paper's results, regenerated", "", header, ""]
    for res, engine in zip(results, engines, strict=True):
        out += [f"## {res.title}", "", f"*Engine: {engine}.*", ""]
        for block in res.blocks:
            if isinstance(block, FigureRef):
                out += [f"![{block.caption}]({block.file})", "", f"*{block.caption}*", ""]
            elif isinstance(block, Table):
                out.append("| " + " | ".join(_cell(c) for c in block.header) + " |")
                out.append("|" + "---|" * len(block.header))
                out += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in block.rows]
                out.append("")
            else:
                out += [block, ""]
    return "\n".join(out)


def _html(results: Sequence[StepResult], engines: Sequence[str], header: str) -> str:
    e = html.escape
    out = [
        "<!DOCTYPE html>",
        '<html><head><meta charset="utf-8"><title>cruise_smc report</title>',
        "<style>body{font-family:sans-serif;max-width:60em;margin:auto}"
        "table{border-collapse:collapse}td,th{border:1px solid #999;padding:2px 6px}"
        "img{max-width:100%}</style></head><body>",
        "<h1>cruise_smc: the paper's results, regenerated</h1>",
        f"<p>{e(header)}</p>",
    ]
    for res, engine in zip(results, engines, strict=True):
        out.append(f"<h2>{e(res.title)}</h2>")
        out.append(f"<p><em>Engine: {e(engine)}.</em></p>")
        for block in res.blocks:
            if isinstance(block, FigureRef):
                out.append(
                    f'<figure><img src="{e(block.file)}" alt="{e(block.caption)}">'
                    f"<figcaption>{e(block.caption)}</figcaption></figure>"
                )
            elif isinstance(block, Table):
                out.append("<table><tr>" + "".join(f"<th>{e(h)}</th>" for h in block.header))
                out += [
                    "<tr>" + "".join(f"<td>{e(c)}</td>" for c in row) + "</tr>"
                    for row in block.rows
                ]
                out.append("</table>")
            else:
                out.append(f"<p>{e(block)}</p>")
    out.append("</body></html>")
    return "\n".join(out)


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


@dataclass(frozen=True)
class Report:
    """The results of :func:`reproduce` and the files it wrote."""

    out: Path
    results: tuple[StepResult, ...]
    markdown: Path
    html: Path
    numbers: Path

    def numbers_dict(self) -> dict[str, dict[str, Any]]:
        """``{step key: numbers}``."""
        return {r.key: r.numbers for r in self.results}


class ReproduceInterrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`reproduce`: no report was written.

    Attributes
    ----------
    out : Path
        The output folder.
    completed : tuple of StepResult
        The steps that ran to the end, in order; their figures are in ``out``.
    interrupted : str
        The key of the step that was running (its figures were removed), or ``"report"``
        when every step had run and the report was being written.
    not_run : tuple of str
        The keys of the chosen steps that did not run to the end (``interrupted`` first).
    """

    def __init__(
        self,
        out: Path,
        completed: tuple[StepResult, ...],
        interrupted: str,
        not_run: tuple[str, ...],
    ) -> None:
        done = ", ".join(r.key for r in completed) or "none"
        where = (
            "while writing the report" if interrupted == "report" else f"during step {interrupted}"
        )
        super().__init__(
            f"interrupted {where}; completed: {done}; not run: {', '.join(not_run) or 'none'}; "
            "no report written"
        )
        self.out = out
        self.completed = completed
        self.interrupted = interrupted
        self.not_run = not_run
