"""User-facing errors.

Everything a user can cause (a bad file, a wrong unit, a time outside the ephemeris or the weather) raises a
subclass of :class:`Mh370Error`, whose message is one line that starts with the key, option or file at fault.
The CLI prints it as ``mh370nlp: error: <message>`` and exits with status 2; it never shows a traceback for
these.
"""

from __future__ import annotations

from pathlib import Path


class Mh370Error(Exception):
    """Base class of all errors a user can cause and fix."""


class DataFileError(Mh370Error):
    """A data or weather file is missing, unreadable or malformed."""

    def __init__(self, path: str | Path, fault: str):
        self.path = str(path)
        self.fault = fault
        super().__init__(f"{self.path}: {fault}")


class DomainError(Mh370Error):
    """A time or position lies outside what a model or a data set covers."""


class EphemerisRangeError(DomainError):
    """A time outside the satellite ephemeris."""


class WeatherDomainError(DomainError):
    """A point outside the weather grid, with the policy set to raise."""


class ProblemFileError(Mh370Error):
    """A problem file has an unknown key, a wrong type or unit, a value out of range, or an impossible time.

    The message is one line, ``<key>: <fault> (<file>)``; a fault of the file itself (missing, empty, not
    TOML) has no key and reads ``<file>: <fault>``."""

    def __init__(self, path: str | Path, key: str | None, fault: str):
        self.path = str(path)
        self.key = key
        self.fault = " ".join(str(fault).split())  # one line, whatever a library's message held
        super().__init__(f"{key}: {self.fault} ({self.path})" if key else f"{self.path}: {self.fault}")


class SolveError(Mh370Error):
    """A solve that failed; carries the solver's status."""


class OutputPathError(DataFileError):
    """An output path that must not or cannot be written (a link, a FIFO, a folder, a read-only folder)."""


class DocumentError(DataFileError):
    """A result document (solution, sweep summary, BFO-latitude run) that is missing, not JSON or not valid."""
