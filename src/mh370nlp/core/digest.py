"""Content digests of input files: results name their inputs by content (sha256), not only by path."""

from __future__ import annotations

import hashlib
from pathlib import Path

from .errors import DataFileError


def sha256_file(path: str | Path) -> str:
    """Hex sha256 of a file's bytes; one-line :class:`DataFileError` when it cannot be read."""
    h = hashlib.sha256()
    try:
        with open(path, "rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                h.update(chunk)
    except OSError as exc:
        raise DataFileError(path, f"cannot read: {exc.strerror or exc}") from None
    return h.hexdigest()
