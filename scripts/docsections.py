"""The sections of docs/reproduction.md that scripts write, each between ``<!-- NAME:begin -->`` and
``<!-- NAME:end -->``: one script owns each, and the others keep it when they rewrite the page."""

from __future__ import annotations

from pathlib import Path


def markers(name: str) -> tuple[str, str]:
    return f"<!-- {name}:begin -->", f"<!-- {name}:end -->"


def section(text: str, name: str) -> str | None:
    """The section ``name`` of ``text``, markers included (``None`` when it has none)."""
    b, e = markers(name)
    if b in text and e in text:
        return text[text.index(b) : text.index(e) + len(e)]
    return None


def write_section(path: Path, name: str, body: str) -> None:
    """Put ``body`` between the markers of ``name`` in the file ``path`` (appended when it has none yet)."""
    b, e = markers(name)
    text = path.read_text() if path.exists() else ""
    block = f"{b}\n{body}\n{e}"
    old = section(text, name)
    text = text.replace(old, block) if old is not None else text.rstrip("\n") + "\n\n" + block + "\n"
    path.write_text(text)
