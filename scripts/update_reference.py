"""Regenerate the problem-file JSON Schema and the key reference at the end of docs/cli.md (no solves)."""

from __future__ import annotations

from pathlib import Path

from mh370nlp.inputs.reference import reference_markdown, write_schema

ROOT = Path(__file__).resolve().parents[1]
MARK = "## Problem files"


def main() -> None:
    write_schema()
    doc = ROOT / "docs" / "cli.md"
    text = doc.read_text()
    i = text.find(MARK)
    if i < 0:
        raise SystemExit(f"{doc}: no '{MARK}' section to replace")
    doc.write_text(text[:i] + reference_markdown())


if __name__ == "__main__":
    main()
