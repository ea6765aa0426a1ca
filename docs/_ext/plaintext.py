"""Docstrings as the package writes them: light reST (``literals``, roles, Google sections) in
plain text where ``|x|`` is an absolute value, not a substitution reference. ``|`` outside
``literals`` is escaped before autodoc parses a docstring."""

from __future__ import annotations

import re

LITERAL = re.compile(r"(``.*?``)")


def escape_bars(app, what, name, obj, options, lines: list[str]) -> None:
    for i, line in enumerate(lines):
        if "|" in line:
            lines[i] = "".join(part if part.startswith("``") else part.replace("|", r"\|")
                               for part in LITERAL.split(line))


def setup(app):
    app.connect("autodoc-process-docstring", escape_bars)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
