"""``cruise-smc explore``: the phase-plane explorer served on this machine
(:func:`cruise_smc.explore.serve`, imported when the command runs: Bokeh is an optional
dependency)."""

from __future__ import annotations

import argparse

from .base import PROG, Parser


def add_parser(sub: argparse._SubParsersAction[Parser]) -> None:
    """Add the ``explore`` subcommand to ``sub``."""
    p = sub.add_parser(
        "explore",
        help="interactive phase-plane explorer in the browser (needs the explore extra)",
        description="Serve the phase-plane explorer (cruise_smc.explore, Bokeh) on this machine "
        "and open it in the browser; everything is served locally. Ctrl-C stops it.",
    )
    p.add_argument("--port", type=int, default=5006, help="port (default 5006; 0: any free)")
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1)")
    p.add_argument("--no-browser", action="store_true", help="do not open a browser")
    p.set_defaults(func=run)


def run(ns: argparse.Namespace) -> int:
    """Check ``--port`` and serve the explorer until Ctrl-C; return its exit status."""
    from ..explore import serve

    if not 0 <= ns.port <= 65535:
        raise ValueError(f"--port must be in 0..65535, got {ns.port}")
    return serve(ns.port, ns.host, open_browser=not ns.no_browser, announce=_announce)


def _announce(url: str) -> None:
    print(f"{PROG} explore: serving the phase-plane explorer at {url} (Ctrl-C stops)", flush=True)
