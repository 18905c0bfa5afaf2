"""Problem files that extend another: ``extends = "../pleter2016.toml"`` and only what differs.

:func:`read_chain` reads a problem file and the chain of bases it extends, and merges them into one document,
which the model then validates as a whole.  The rules (:data:`MERGE_RULES`, stated in docs/cli.md and in the
JSON Schema's description):

* ``extends`` is a path relative to the file that states it (or absolute); a base may extend another, and the
  chain is merged from its far end: each file's keys over those of the file it extends.
* Tables merge key by key, recursively: a file that extends may give one key of a section, or omit the section.
* Anything else a file states replaces the base's: a number, a string, an array (``manoeuvre_fl``,
  ``sweep.region``) and every table that states *one thing*: a parameter's bounds ``{lower, upper, free,
  start}``, an axis ``{lower, upper, step}`` and ``cruise.waypoint``.  Such a table is replaced whole, not
  merged, because its keys mean something only together: bounds narrowed in a file that extends must not keep
  the base's ``free = false`` or a ``start`` of the base's wider range unseen.
* Nothing can be removed: a file states what it adds or changes.  A base that holds what a hypothesis must not
  have (another search box, another speed's bounds) is the wrong base.
* Relative paths (``weather.path``, ``observations.handshakes``) are relative to the file that states them.
* The merged problem's ``sha256`` covers every file of the chain, so an edit of a base makes another setup.
* Faults name the file and key at fault: a fault of a base's file (missing, not a regular file, not TOML), a
  cycle (``a -> b -> a``) or a chain longer than :data:`MAX_CHAIN` files is a fault of the ``extends`` key that
  names it; a bad key or value is a fault of the file that states it.
"""

from __future__ import annotations

import hashlib
import os
import tomllib
import types
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Union, get_args, get_origin

from pydantic import BaseModel

from ..core.errors import ProblemFileError
from .files import InputFileFault, read_input

MAX_CHAIN = 16  # files in a chain of extends; more is a mistake, never a hypothesis
PATH_KEYS = (("weather", "path"), ("observations", "handshakes"))  # the keys that hold paths relative to the file
MERGE_RULES = (
    'A problem file may extend another: extends = "../pleter2016.toml" (relative to the file that states it) '
    "and give only what differs; the base may extend another in turn. Tables merge key by key, recursively, so "
    "a file that extends may omit any section or key its base gives. Everything else a file states replaces the "
    "base's: numbers, strings, arrays, and the tables that state one thing, replaced whole: a parameter's "
    "bounds {lower, upper, free, start}, an axis {lower, upper, step} and cruise.waypoint (so that bounds "
    "narrowed by a file that extends never keep the base's free = false or start unseen). Nothing can be "
    "removed. Relative paths (weather.path, observations.handshakes) are relative to the file that states them. "
    "The problem's sha256 covers every file of the chain. A fault names the file and the key at fault; a "
    "missing base, a base that is not a problem file, or a cycle is a fault of the extends key that names it."
)


# ------------------------------------------------------------------------------- one file
def read_document(path: Path) -> tuple[bytes, dict[str, Any]]:
    """The bytes and the TOML table of one problem file; a fault of the file itself raises
    :class:`ProblemFileError` with no key (``<file>: <fault>``)."""
    try:
        raw = read_input(path)
    except InputFileFault as exc:
        raise ProblemFileError(path, None, exc.fault) from None
    if b"\x00" in raw:
        raise ProblemFileError(path, None, "a binary file, not a TOML problem file")
    try:
        text = raw.decode("utf-8-sig")  # a leading byte-order mark is accepted
    except UnicodeDecodeError as exc:
        raise ProblemFileError(path, None, f"not UTF-8 text (byte {exc.start}): not a TOML problem file") from None
    if not text.strip():
        raise ProblemFileError(path, None, "is empty (a problem file needs name, [start], [cruise], [parameters])")
    try:
        return raw, tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ProblemFileError(path, None, f"not valid TOML: {exc}") from None
    except RecursionError:
        raise ProblemFileError(path, None, "not valid TOML: nested too deeply") from None


def _absolute_paths(doc: dict[str, Any], folder: Path) -> None:
    """Make the relative paths a file states relative to its own folder (in place)."""
    for section, key in PATH_KEYS:
        table = doc.get(section)
        value = table.get(key) if isinstance(table, dict) else None
        if isinstance(value, str) and value and "\x00" not in value and not os.path.isabs(value):
            table[key] = str((folder / value).resolve())


def _base_path(path: Path, doc: dict[str, Any]) -> Path | None:
    """The file ``doc`` (read from ``path``) extends, or None; a bad ``extends`` value is a fault of ``path``."""
    if "extends" not in doc:
        return None
    value = doc.pop("extends")
    if not isinstance(value, str):
        kind = {bool: "boolean", int: "integer", float: "float", dict: "table", list: "array"}.get(type(value), "")
        raise ProblemFileError(path, "extends", f"expected a string (the base problem file), got {kind} {value!r}")
    if not value.strip() or "\x00" in value:
        raise ProblemFileError(path, "extends", f"expected the path of the base problem file, got {value!r}")
    return Path(os.path.normpath(path.parent / value))


# ------------------------------------------------------------------------------- merging
class _Mapping:
    """(the kind of a table of named tables: ``search``, ``sweep.starts``, ``sweep.screen``)"""

    def __init__(self, value_model: type[BaseModel]):
        self.value_model = value_model


def _unwrap(tp: Any) -> Any:
    origin = get_origin(tp)
    if origin is Annotated:
        return _unwrap(get_args(tp)[0])
    if origin in (Union, types.UnionType):
        args = [a for a in get_args(tp) if a is not type(None)]
        return _unwrap(args[0]) if len(args) == 1 else None
    return tp


def table_kind(model: Any, key: str) -> Any:
    """What ``key`` is in ``model``: a table model (merged), a :class:`_Mapping`, or None (replaced whole:
    a value, a table that states one thing, or a key the model does not know)."""
    if isinstance(model, _Mapping):
        return model.value_model
    fields = getattr(model, "model_fields", None)
    if not fields or key not in fields:
        return None
    tp = _unwrap(fields[key].annotation)
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        return None if getattr(tp, "MERGE_WHOLE", False) else tp
    if get_origin(tp) is dict:
        value = _unwrap(get_args(tp)[1])
        return _Mapping(value) if isinstance(value, type) and issubclass(value, BaseModel) else None
    return None


def whole_tables(model: type[BaseModel]) -> set[str]:
    """The names of the table models below ``model`` that a file that extends replaces whole."""
    out: set[str] = set()
    for f in model.model_fields.values():
        tp = _unwrap(f.annotation)
        if get_origin(tp) is dict:
            tp = _unwrap(get_args(tp)[1])
        if isinstance(tp, type) and issubclass(tp, BaseModel):
            out |= {tp.__name__} if getattr(tp, "MERGE_WHOLE", False) else whole_tables(tp)
    return out


def _record(provenance: dict[tuple, int], where: tuple, value: Any, kind: Any, file: int) -> None:
    """Note that file ``file`` states ``value`` at ``where`` (each leaf, and each table replaced whole)."""
    if isinstance(value, dict) and kind is not None:
        for k, v in value.items():
            _record(provenance, (*where, k), v, table_kind(kind, k), file)
    elif isinstance(value, dict):  # a table replaced whole, or one the model does not know
        provenance[where] = file
        for k, v in value.items():
            _record(provenance, (*where, k), v, None, file)
    else:
        provenance[where] = file


def _overlay(base: dict, over: dict, model: Any, where: tuple, provenance: dict[tuple, int], file: int) -> dict:
    out = dict(base)
    for key, value in over.items():
        kind, at = table_kind(model, key), (*where, key)
        if isinstance(value, dict) and isinstance(out.get(key), dict) and kind is not None:
            out[key] = _overlay(out[key], value, kind, at, provenance, file)
            continue
        for stale in [p for p in provenance if p[: len(at)] == at]:
            del provenance[stale]
        out[key] = value
        _record(provenance, at, value, kind, file)
    return out


# ------------------------------------------------------------------------------- the chain
@dataclass(frozen=True)
class Chain:
    """A problem file and the bases it extends, merged.

    ``files`` runs from the file given to the last base; ``document`` is the merged TOML table (``extends``
    removed, relative paths made absolute); ``provenance`` maps each key path stated to the index in ``files``
    of the file whose value it holds."""

    files: tuple[Path, ...]
    raws: tuple[bytes, ...]
    document: dict[str, Any]
    provenance: dict[tuple, int]

    @property
    def sha256(self) -> str:
        """The file's sha256; for a file that extends, the sha256 of the lines of its chain's sha256s (the file
        given first), so that an edit of any file of the chain makes another setup."""
        digests = [hashlib.sha256(raw).hexdigest() for raw in self.raws]
        if len(digests) == 1:
            return digests[0]
        return hashlib.sha256("\n".join(digests).encode()).hexdigest()

    def blame(self, parts: tuple) -> Path:
        """The file that states the key at ``parts`` (or what is below it); the file given when none does (a
        missing key is the fault of the file given)."""
        for n in range(len(parts), 0, -1):
            if parts[:n] in self.provenance:
                return self.files[self.provenance[parts[:n]]]
        below = [i for p, i in self.provenance.items() if p[: len(parts)] == parts]
        return self.files[min(below)] if below and parts else self.files[0]


def read_chain(path: str | Path, model: type[BaseModel]) -> Chain:
    """Read ``path`` and the bases it extends, and merge them (the rules of this module's docstring); ``model``
    (the problem-file model) says which tables merge.  Raises :class:`ProblemFileError` naming the file and key."""
    path = Path(path)
    files: list[Path] = []
    raws: list[bytes] = []
    docs: list[dict[str, Any]] = []
    seen: dict[str, int] = {}
    current: Path | None = path
    while current is not None:
        real = os.path.realpath(current)
        if real in seen:
            cycle = " -> ".join(str(f) for f in files[seen[real] :])
            raise ProblemFileError(files[-1], "extends", f"a cycle: {cycle} -> {current}")
        if len(files) == MAX_CHAIN:
            raise ProblemFileError(files[-1], "extends", f"more than {MAX_CHAIN} files in the chain of extends")
        try:
            raw, doc = read_document(current)
        except ProblemFileError as exc:
            if not files or exc.key is not None:
                raise
            raise ProblemFileError(files[-1], "extends", f"{current}: {exc.fault}") from None
        seen[real] = len(files)
        files.append(current)
        raws.append(raw)
        docs.append(doc)
        current = _base_path(current, doc)
        _absolute_paths(doc, files[-1].parent)
    provenance: dict[tuple, int] = {}
    merged: dict[str, Any] = {}
    for i in range(len(docs) - 1, -1, -1):
        merged = _overlay(merged, docs[i], model, (), provenance, i)
    return Chain(tuple(files), tuple(raws), merged, provenance)
