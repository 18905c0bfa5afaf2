"""Digests: a file's content hash (results name their inputs by content, not only by path) and the short id hash
of a value (the stable ids of starts, tasks, basins and setups, so that a re-run finds what it did before)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from .errors import DataFileError

ID_LENGTH = 16  # hex digits of an id: 64 bits, no collision among the millions of tasks of a run


def sha256_file(path: str | Path) -> str:
    """Hex sha256 of a file's bytes; a one-line :class:`DataFileError` when it is missing, not a file, or
    cannot be read."""
    path = Path(path)
    if not path.exists():
        raise DataFileError(path, "file not found")
    if not path.is_file():
        raise DataFileError(path, "not a file")
    try:
        with path.open("rb") as fh:
            return hashlib.file_digest(fh, "sha256").hexdigest()
    except OSError as exc:
        raise DataFileError(path, f"cannot read: {exc.strerror or exc}") from None


def short_id(value: Any, default=None) -> str:
    """The id of a JSON-able ``value``: the first :data:`ID_LENGTH` hex digits of the sha256 of its JSON text
    (keys sorted, so that equal values give equal ids).  ``default`` converts what JSON does not know (as
    :func:`json.dumps`'s)."""
    text = json.dumps(value, sort_keys=True, default=default)
    return hashlib.sha256(text.encode()).hexdigest()[:ID_LENGTH]
