"""What is generated from the output models: the JSON Schemas that ship in ``mh370nlp/results/schemas``.

``make schemas`` (``python -m mh370nlp.results.reference``, also run by ``scripts/update_reference.py``) rewrites
one schema per document of :data:`mh370nlp.results.model.DOCUMENTS`; a test checks that the shipped files are
the ones generated now.  Each schema is self-contained: a document that embeds solutions (a sweep summary, a
comparison) holds the solution's definitions in its own ``$defs``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from pydantic.json_schema import GenerateJsonSchema

from .documents import schema_path
from .io import atomic_write_text
from .model import DOCUMENTS, Document

ID_BASE = "https://mh370nlp.invalid/schemas/"
DRAFT = "https://json-schema.org/draft/2020-12/schema"


class _Generate(GenerateJsonSchema):
    """pydantic's generator without a title on every property (the key is its name) and without the default of
    an optional key (None: the key is left out)."""

    def field_title_should_be_set(self, schema) -> bool:
        return False

    def default_schema(self, schema):
        if schema.get("default", ...) is None:
            return self.generate_inner(schema["schema"])
        return super().default_schema(schema)


def _one_line(node: Any) -> Any:
    """Every description on one line (docstrings wrap)."""
    if isinstance(node, dict):
        return {
            k: " ".join(v.split()) if k == "description" and isinstance(v, str) else _one_line(v)
            for k, v in node.items()
        }
    if isinstance(node, list):
        return [_one_line(v) for v in node]
    return node


def json_schema(model: type[Document]) -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of the documents of ``model``, generated from it."""
    schema = model.model_json_schema(schema_generator=_Generate)
    head = {"$schema": DRAFT, "$id": ID_BASE + model.SCHEMA_FILE, "title": model.TITLE}
    schema.pop("title", None)
    return _one_line({**head, "description": schema.pop("description", ""), **schema})


def schema_text(model: type[Document]) -> str:
    return json.dumps(json_schema(model), indent=1, ensure_ascii=False) + "\n"


def write_schemas() -> list[Path]:
    """Write the schema of every document atomically; returns the paths."""
    return [atomic_write_text(schema_path(m), schema_text(m)) for m in DOCUMENTS]


if __name__ == "__main__":
    for p in write_schemas():
        print(f"wrote {p}")
