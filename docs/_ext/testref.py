"""The ``{testref}`` role: a link from a formula to the test that checks it, verified at build.

``{testref}`tests/core/test_fuzz.py::test_invariants_hold_on_random_runs``` renders the path and the
test name, and the build fails (a warning, turned into an error by ``-W``) when the file does not
exist or no longer defines that test (``def name`` in Python, ``fn name`` in Rust). So the
theory pages cannot keep pointing at a test that was renamed or removed.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from docutils import nodes
from sphinx.application import Sphinx
from sphinx.util import logging

logger = logging.getLogger(__name__)


def _defines(text: str, name: str) -> bool:
    pattern = rf"^\s*(?:async\s+)?(?:def|fn)\s+{re.escape(name)}\b"
    return re.search(pattern, text, flags=re.MULTILINE) is not None


def role_testref(
    name: str,
    rawtext: str,
    text: str,
    lineno: int,
    inliner: Any,
    options: dict[str, Any] | None = None,
    content: list[str] | None = None,
) -> tuple[list[nodes.Node], list[nodes.system_message]]:
    """Check ``path[::function]`` against the repository and render it as a literal."""
    env = inliner.document.settings.env
    root = Path(env.config.testref_root)
    path, _, func = text.strip().partition("::")
    where = (env.docname, lineno)
    file = root / path
    if not file.is_file():
        logger.warning("testref: no file %s", path, location=where)
    elif func and not _defines(file.read_text(encoding="utf-8"), func):
        logger.warning("testref: %s defines no test %s", path, func, location=where)
    node = nodes.literal(rawtext, text.strip(), classes=["testref"])
    return [node], []


def setup(app: Sphinx) -> dict[str, Any]:
    """Register the role and its configuration value (the repository root)."""
    app.add_config_value("testref_root", "..", "env")
    app.add_role("testref", role_testref)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
