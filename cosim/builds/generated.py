"""Generated sections of checked-in files: one way to write them, one way to check them.

A generated section sits between two marker lines that name what writes it, e.g. in Markdown::

    <!-- BEGIN GENERATED: variables (mr-cosim docs) -->
    ...
    <!-- END GENERATED: variables -->

and in C ``/* BEGIN GENERATED: ... */`` / ``/* END GENERATED: ... */``. :func:`replace_block`
puts new content between the markers of one block; the writers (``mr-cosim docs``,
:mod:`cosim.builds.docs`, :func:`cosim.native.update_law_header`) and the tests that fail on a stale
section share it, so what is checked is exactly what the command writes.
"""

from __future__ import annotations

import re

__all__ = ["markers", "replace_block", "block_content"]

_STYLES = {"md": ("<!-- ", " -->"), "c": ("/* ", " */")}


def markers(name: str, style: str = "md") -> tuple[str, str]:
    """The begin and end marker lines of block ``name``.

    Parameters
    ----------
    name : str
        Block name, e.g. ``"variables"``.
    style : {"md", "c"}
        Comment syntax of the file.

    Returns
    -------
    tuple of str
        ``(begin, end)``, without line ends.
    """
    a, b = _STYLES[style]
    return f"{a}BEGIN GENERATED: {name} (mr-cosim docs){b}", f"{a}END GENERATED: {name}{b}"


def _span(text: str, name: str, style: str) -> tuple[int, int]:
    begin, end = markers(name, style)
    m = re.search(re.escape(begin) + r"\n(.*?)" + re.escape(end), text, flags=re.DOTALL)
    if m is None:
        raise ValueError(f"no generated block {name!r} (marker {begin!r} ... {end!r})")
    return m.start(1), m.end(1)


def block_content(text: str, name: str, style: str = "md") -> str:
    """The current content of block ``name`` in ``text``.

    Parameters
    ----------
    text : str
        The file's text.
    name : str
        Block name.
    style : {"md", "c"}
        Comment syntax.

    Returns
    -------
    str
        The lines between the markers (with their line ends).

    Raises
    ------
    ValueError
        If the markers are missing.
    """
    a, b = _span(text, name, style)
    return text[a:b]


def replace_block(text: str, name: str, content: str, style: str = "md") -> str:
    """``text`` with the content of block ``name`` replaced by ``content``.

    Parameters
    ----------
    text : str
        The file's text.
    name : str
        Block name.
    content : str
        New content (a line end is added if missing).
    style : {"md", "c"}
        Comment syntax.

    Returns
    -------
    str
        The new text.

    Raises
    ------
    ValueError
        If the markers are missing.
    """
    a, b = _span(text, name, style)
    if content and not content.endswith("\n"):
        content += "\n"
    return text[:a] + content + text[b:]
