"""The result documents of the package and their JSON Schemas: one reader, one validator, one writer.

Every document the package writes carries ``kind`` and ``schema_version`` and is described by a JSON Schema that
ships in ``mh370nlp/results/schemas``:

=========================  ===============================  ==================================
kind                       what                             schema
=========================  ===============================  ==================================
``mh370nlp.solution``      one fitted trajectory            ``solution.schema.json``
``mh370nlp.sweep``         a sweep's ``summary.json``       ``summary.schema.json``
``mh370nlp.bfo_latitude``  BFO-only latitude runs           ``bfo_latitude.schema.json``
``mh370nlp.comparison``    ``mh370nlp compare``'s table     ``comparison.schema.json``
=========================  ===============================  ==================================

:func:`write_document` validates, then writes atomically (:mod:`mh370nlp.results.io`); :func:`read_document`
reads, checks the kind and validates; :func:`read_result` also takes a sweep folder.  Faults are one-line
:class:`~mh370nlp.core.errors.DocumentError` naming the file.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

from ..core.errors import DocumentError
from .io import atomic_write_text, json_safe

SOLUTION_KIND = "mh370nlp.solution"
SWEEP_KIND = "mh370nlp.sweep"
BFOLAT_KIND = "mh370nlp.bfo_latitude"
COMPARISON_KIND = "mh370nlp.comparison"
SCHEMA_FILES = {
    SOLUTION_KIND: "solution.schema.json",
    SWEEP_KIND: "summary.schema.json",
    BFOLAT_KIND: "bfo_latitude.schema.json",
    COMPARISON_KIND: "comparison.schema.json",
}
RESULT_KINDS = (SOLUTION_KIND, SWEEP_KIND, BFOLAT_KIND)  # what read_result (plot, export) takes
SUMMARY_FILE = "summary.json"
ENDPOINTS_FILE = "endpoints.geojson"


@cache
def _schema_text(kind: str) -> str:
    return (resources.files("mh370nlp.results") / "schemas" / SCHEMA_FILES[kind]).read_text()


def schema(kind: str) -> dict[str, Any]:
    """The JSON Schema of the documents of ``kind`` (a fresh copy)."""
    if kind not in SCHEMA_FILES:
        raise ValueError(f"unknown document kind {kind!r}; known: {', '.join(SCHEMA_FILES)}")
    return json.loads(_schema_text(kind))


@cache
def _validator(kind: str):
    import jsonschema
    from referencing import Registry, Resource

    registry = Registry()
    for other in SCHEMA_FILES:  # a sweep summary refers to the solution schema by its $id
        s = schema(other)
        if "$id" in s:
            registry = registry.with_resource(s["$id"], Resource.from_contents(s))
    return jsonschema.Draft202012Validator(schema(kind), registry=registry)


def validate(doc: dict[str, Any], kind: str | None = None) -> None:
    """Raise ``jsonschema.ValidationError`` unless ``doc`` is a valid document of ``kind`` (default: its own)."""
    kind = kind or (doc.get("kind") if isinstance(doc, dict) else None)
    if kind not in SCHEMA_FILES:
        import jsonschema

        raise jsonschema.ValidationError(f"unknown document kind {kind!r}")
    _validator(kind).validate(doc)


def document_text(doc: dict[str, Any], *, indent: int | None = 2) -> str:
    """The JSON text of a document: NaN and infinities become null, then the text is validated."""
    text = json.dumps(json_safe(doc), indent=indent, allow_nan=False)
    validate(json.loads(text))
    return text


def write_document(path: str | Path, doc: dict[str, Any], *, indent: int | None = 2) -> Path:
    """Validate ``doc`` against the schema of its kind and write it atomically to ``path``."""
    return atomic_write_text(path, document_text(doc, indent=indent) + "\n")


def _reject_constant(name: str):
    raise ValueError(f"non-finite number {name} (not allowed in JSON)")


def read_json(path: str | Path) -> Any:
    """Parse a JSON file; one-line :class:`DocumentError` when it is missing, unreadable or not JSON."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise DocumentError(path, "no such file") from None
    except IsADirectoryError:
        raise DocumentError(path, "is a folder, not a file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DocumentError(path, f"cannot read: {getattr(exc, 'strerror', None) or exc}") from None
    try:
        return json.loads(text, parse_constant=_reject_constant)
    except ValueError as exc:
        raise DocumentError(path, f"not valid JSON: {exc}") from None


def read_document(path: str | Path, kinds: tuple[str, ...] | None = None) -> dict[str, Any]:
    """Read, check the kind of (one of ``kinds``, default any known kind) and validate a document."""
    import jsonschema

    path = Path(path)
    kinds = kinds or tuple(SCHEMA_FILES)
    doc = read_json(path)
    kind = doc.get("kind") if isinstance(doc, dict) else None
    if kind not in kinds:
        got = f"kind {kind!r}" if isinstance(doc, dict) else f"a JSON {type(doc).__name__}"
        raise DocumentError(path, f"{got} is not one of {', '.join(kinds)}")
    try:
        validate(doc, kind)
    except jsonschema.ValidationError as exc:
        where = getattr(exc, "json_path", None) or "$"
        msg = " ".join(exc.message.split())
        msg = msg if len(msg) <= 160 else msg[:157] + "..."
        raise DocumentError(path, f"not a valid {kind} document at {where}: {msg}") from None
    return doc


@dataclass(frozen=True)
class ResultInput:
    """A result read from disk: ``doc`` (validated), its ``kind``, the file it came from, and for a sweep the
    ``endpoints`` GeoJSON beside it (or None)."""

    kind: str
    path: Path
    doc: dict[str, Any]
    endpoints: dict[str, Any] | None = None

    @property
    def solutions(self) -> list[dict[str, Any]]:
        """The solution documents it holds (one for a solution file, a sweep's solutions, none otherwise)."""
        if self.kind == SOLUTION_KIND:
            return [self.doc]
        return list(self.doc.get("solutions", [])) if self.kind == SWEEP_KIND else []

    @property
    def runs(self) -> list[dict[str, Any]]:
        """The BFO-latitude runs it holds (none for a solution or a sweep)."""
        return list(self.doc.get("runs", [])) if self.kind == BFOLAT_KIND else []

    @property
    def name(self) -> str:
        if self.kind == BFOLAT_KIND:
            return str(self.doc.get("method", {}).get("name", "bfo-latitude"))
        return str(self.doc.get("problem", {}).get("name", ""))


def read_result(path: str | Path) -> ResultInput:
    """A solution JSON, a sweep folder (or its summary.json, with endpoints.geojson beside it) or a
    BFO-latitude JSON, read and validated."""
    path = Path(path)
    folder = None
    if path.is_dir():
        folder = path
        path = path / SUMMARY_FILE
        if not path.is_file():
            raise DocumentError(folder, f"a folder without {SUMMARY_FILE} (not a sweep folder)")
    elif not path.exists():
        raise DocumentError(path, "no such file or folder")
    doc = read_document(path, RESULT_KINDS)
    endpoints = None
    if doc["kind"] == SWEEP_KIND:
        gpath = (folder or path.parent) / ENDPOINTS_FILE
        if gpath.is_file():
            endpoints = read_json(gpath)
            if not (
                isinstance(endpoints, dict)
                and endpoints.get("type") == "FeatureCollection"
                and isinstance(endpoints.get("features"), list)
            ):
                raise DocumentError(gpath, "not a GeoJSON FeatureCollection")
    return ResultInput(doc["kind"], path, doc, endpoints)
