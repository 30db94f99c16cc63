"""The HTML of a sweep's result in a notebook (its ``_repr_html_``): how many samples ran of
the maximum, what stopped it, its fractions (or quantiles) and the time it took."""

from __future__ import annotations

import html
import math

#: What each value of ``stopped_by`` means, as a notebook shows it.
STOPPED_BY = {
    "n": "every sample ran",
    "until": "the precision targets were met",
    "interrupt": "interrupted (Ctrl-C or a kernel interrupt): what ran is kept",
}


def sweep(
    title: str,
    done: int,
    maximum: int,
    stopped_by: str,
    rows: list[tuple[str, str]],
    seconds: float,
) -> str:
    """A small table: ``title``, ``done`` of ``maximum`` samples, why it stopped, one row per
    ``(name, value)`` of ``rows`` and the seconds taken (``nan``: unknown, not shown)."""
    took = "" if math.isnan(seconds) else f", {seconds:.3g} s"
    head = (
        f"<b>{html.escape(title)}</b>: {done:,} of {maximum:,} samples{took}; "
        f"stopped: {html.escape(STOPPED_BY.get(stopped_by, stopped_by))}"
    )
    body = "".join(
        f"<tr><td style='text-align:left'>{html.escape(k)}</td>"
        f"<td style='text-align:left'>{html.escape(v)}</td></tr>"
        for k, v in rows
    )
    return f"<div class='cruise-smc-sweep'><p>{head}</p><table>{body}</table></div>"
