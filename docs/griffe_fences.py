"""A griffe extension for the API reference (mkdocs.yml names it): fences the docstrings' plain-text blocks.

fleet's docstrings are Google style with doctests in the prose (tests/test_doctests.py runs them) and,
here and there, reStructuredText tables. Markdown would read a doctest as a paragraph (and
``[a]\\n[b]`` in its output as a link), and a table as one long line. This wraps each run of
doctest lines, up to the blank line that ends it, in a ``pycon`` fence, and each simple table
(``====`` borders) in a ``text`` fence, before mkdocstrings parses the docstring.
"""

from __future__ import annotations

import re

import griffe

_BORDER = re.compile(r"^\s*=+( +=+)+\s*$")


def _indent(line: str) -> str:
    return line[: len(line) - len(line.lstrip())]


def fence(text: str) -> str:
    """``text`` with each doctest (its ``>>>`` lines and their output, up to a blank line) and each
    simple table (three ``====`` border lines) inside a fence, indented as the block is."""
    lines, out, i = text.split("\n"), [], 0
    while i < len(lines):
        line = lines[i]
        if line.lstrip().startswith(">>>"):
            j = i
            while j < len(lines) and lines[j].strip():
                j += 1
            lang = "pycon"
        elif _BORDER.match(line):
            j, borders = i, 0
            while j < len(lines) and borders < 3:  # a simple table: top, under the header, bottom
                borders += bool(_BORDER.match(lines[j]))
                j += 1
            lang = "text"
        else:
            out.append(line)
            i += 1
            continue
        pad = _indent(line)
        out += [f"{pad}```{lang}", *lines[i:j], f"{pad}```"]
        i = j
    return "\n".join(out)


class DocstringFences(griffe.Extension):
    """Fences every docstring's doctests and simple tables as it is read."""

    def on_instance(self, *, node, obj: griffe.Object, agent, **kwargs) -> None:
        if obj.docstring is not None:
            obj.docstring.value = fence(obj.docstring.value)
