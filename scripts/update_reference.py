"""Regenerate what is generated from the models (no solves): the problem-file JSON Schema, the key reference at the
end of docs/cli.md, and the output documents' JSON Schemas (mh370nlp/results/schemas, also ``make schemas``)."""

from __future__ import annotations

from pathlib import Path

from mh370nlp.inputs.reference import reference_markdown, write_schema
from mh370nlp.results.reference import write_schemas

ROOT = Path(__file__).resolve().parents[1]
MARK = "## Problem files"


def main() -> None:
    write_schema()
    write_schemas()
    doc = ROOT / "docs" / "cli.md"
    text = doc.read_text()
    i = text.find(MARK)
    if i < 0:
        raise SystemExit(f"{doc}: no '{MARK}' section to replace")
    doc.write_text(text[:i] + reference_markdown())


if __name__ == "__main__":
    main()
