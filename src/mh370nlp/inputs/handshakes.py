"""The satellite observations of the night: BTO and BFO per burst, from the 18:25 log-on to 00:19:37.

The values ship as the typed-in, cited table ``mh370nlp/data/handshakes.csv`` (DCA Malaysia /
Inmarsat SU log of 27 May 2014; Ashton et al. 2015 Tables 1 and 6; DSTG 2016 noise levels).
:func:`load_handshakes` reads it, or a user's file with the same columns, into a :class:`HandshakeTable`;
:meth:`HandshakeTable.select` picks subsets by name ("arcs 2-7", "bfo-only", "18:25-18:29", "arc2,arc5").

Units are in the names: ``_s`` seconds after 2014-03-07T00:00:00Z (see :mod:`mh370nlp.timebase`), ``_us``
microseconds, ``_hz`` hertz.
"""

from __future__ import annotations

import csv
import math
import re
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import overload

import numpy as np

from ..core.errors import DataFileError, Mh370Error
from ..core.timebase import format_utc, parse_utc

__all__ = [
    "BFO_ONLY_TIMES_UTC",
    "CHANNELS",
    "Handshake",
    "HandshakeTable",
    "SelectionError",
    "default_handshakes_path",
    "load_handshakes",
]

CHANNELS: tuple[str, ...] = ("R1200", "R600", "C")
"""Channel kinds: R-channel at 1200 or 600 bit/s (these carry a BTO), and the C (voice) channel (BFO only)."""

BFO_ONLY_TIMES_UTC: tuple[str, ...] = ("19:41", "20:41", "21:41", "22:41", "23:14", "00:11")
"""Nominal times of the six BFOs of the BFO-only latitude method (Tas 2015; METHOD.md section 8)."""

_BFO_ONLY_TOLERANCE_S = 120.0  # a usable BFO within this of each nominal time stands for it, s

COLUMNS: tuple[str, ...] = (
    "name",
    "time_utc",
    "channel",
    "channel_name",
    "channel_unit",
    "message",
    "bto_raw_us",
    "bto_us",
    "bto_correction",
    "bfo_hz",
    "sigma_bto_us",
    "sigma_bfo_hz",
    "arc",
    "defines_arc",
    "use_bto",
    "use_bfo",
    "n_bursts",
    "note",
)
"""Columns a handshake file must have (any order; extra columns are ignored)."""


class SelectionError(Mh370Error, ValueError):
    """A selection spec that :meth:`HandshakeTable.select` does not understand, or that matches nothing."""


@dataclass(frozen=True, slots=True)
class Handshake:
    """One observation: a single R- or C-channel burst, or the mean BFO of a voice call.

    Attributes:
        name: short unique id (``arc2``, ``1825a``, ``call2314``, ...).
        time_s: burst time, s after 2014-03-07T00:00:00Z.
        time_utc: the same time as ISO 8601 UTC to the millisecond (``2014-03-08T00:19:29.416Z``).
        channel: ``"R1200"``, ``"R600"`` or ``"C"``.
        channel_name: channel name as logged (``IOR-R600-0-36E1``).
        channel_unit: GES channel unit id as logged.
        message: SU type text as logged.
        bto_raw_us: BTO as logged, us; ``None`` on the C channel.
        bto_us: BTO after correction, us, as the models use it; ``None`` where absent or unusable.
        bto_correction: what was done to the raw BTO, and why.
        bfo_hz: BFO, Hz (for a call, the mean of its bursts).
        sigma_bto_us: 1-sigma BTO noise, us; ``None`` where ``bto_us`` is ``None``.
        sigma_bfo_hz: 1-sigma BFO noise, Hz.
        arc: BTO arc number 1..7 the burst lies on; ``None`` where the BTO is not used.
        defines_arc: this burst stands for its arc (one per arc).
        use_bto: the BTO is usable.
        use_bfo: the BFO is usable.
        n_bursts: number of bursts behind the row (1, or the count averaged into a call mean).
        note: free text.
    """

    name: str
    time_s: float
    time_utc: str
    channel: str
    channel_name: str
    channel_unit: int
    message: str
    bto_raw_us: float | None
    bto_us: float | None
    bto_correction: str
    bfo_hz: float
    sigma_bto_us: float | None
    sigma_bfo_hz: float
    arc: int | None
    defines_arc: bool
    use_bto: bool
    use_bfo: bool
    n_bursts: int
    note: str

    @property
    def clock(self) -> str:
        """``HH:MM:SS.fff`` UTC clock time."""
        return self.time_utc[11:23]


def _fmt(value: float | None, digits: int = 0) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


class HandshakeTable(Sequence[Handshake]):
    """An immutable, time-ordered sequence of :class:`Handshake` records.

    Supports ``len``, iteration, ``table[i]`` (a record) and ``table[i:j]`` (a table), plus column
    arrays (:attr:`times_s`, :attr:`bto_us`, :attr:`bfo_hz`, ...: read-only numpy arrays, NaN where a
    value is absent), :meth:`by_name`, :meth:`select` and :meth:`arcs`.
    """

    __slots__ = ("_rows", "_index", "source")

    def __init__(self, rows: Sequence[Handshake] = (), source: str | None = None):
        """Make a table of ``rows`` (sorted by time, stably); ``source`` names the file they came from."""
        ordered = tuple(sorted(rows, key=lambda h: h.time_s))
        index: dict[str, int] = {}
        for i, h in enumerate(ordered):
            if h.name in index:
                raise ValueError(f"duplicate handshake name {h.name!r}")
            index[h.name] = i
        self._rows: tuple[Handshake, ...] = ordered
        self._index = index
        self.source = source

    # --- sequence protocol
    def __len__(self) -> int:
        return len(self._rows)

    @overload
    def __getitem__(self, i: int) -> Handshake: ...
    @overload
    def __getitem__(self, i: slice) -> HandshakeTable: ...
    def __getitem__(self, i: int | slice) -> Handshake | HandshakeTable:
        if isinstance(i, slice):
            return HandshakeTable(self._rows[i], self.source)
        return self._rows[i]

    def __iter__(self) -> Iterator[Handshake]:
        return iter(self._rows)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, HandshakeTable):
            return NotImplemented
        return self._rows == other._rows

    def __hash__(self) -> int:
        return hash(self._rows)

    def __repr__(self) -> str:
        src = f" from {self.source}" if self.source else ""
        return f"<HandshakeTable: {len(self)} records{src}>\n{self.to_text()}"

    def __str__(self) -> str:
        return self.to_text()

    def to_text(self) -> str:
        """A fixed-width text table, one record a line (BTO in us, BFO in Hz; ``-`` where absent)."""
        head = ("name", "UTC", "chan", "BTO raw us", "BTO us", "s_BTO", "BFO Hz", "s_BFO", "arc", "use", "n")
        lines = [
            (
                h.name,
                h.clock,
                h.channel,
                _fmt(h.bto_raw_us),
                _fmt(h.bto_us),
                _fmt(h.sigma_bto_us),
                _fmt(h.bfo_hz),
                _fmt(h.sigma_bfo_hz),
                "-" if h.arc is None else str(h.arc) + ("*" if h.defines_arc else ""),
                ",".join(k for k, on in (("bto", h.use_bto), ("bfo", h.use_bfo)) if on) or "-",
                str(h.n_bursts),
            )
            for h in self._rows
        ]
        widths = [max(len(r[k]) for r in [head, *lines]) for k in range(len(head))]
        out = [
            "  ".join(c.rjust(w) if k > 2 else c.ljust(w) for k, (c, w) in enumerate(zip(r, widths, strict=True)))
            for r in [head, *lines]
        ]
        out.append("(arc*: the record that defines the arc; s_: 1-sigma noise; n: bursts averaged)")
        return "\n".join(s.rstrip() for s in out)

    # --- columns
    def _array(self, attr: str) -> np.ndarray:
        vals = [getattr(h, attr) for h in self._rows]
        arr = np.array([math.nan if v is None else float(v) for v in vals], dtype=float)
        arr.flags.writeable = False
        return arr

    @property
    def names(self) -> tuple[str, ...]:
        """Record names, in time order."""
        return tuple(h.name for h in self._rows)

    @property
    def times_s(self) -> np.ndarray:
        """Burst times, s after 2014-03-07T00:00:00Z."""
        return self._array("time_s")

    @property
    def bto_us(self) -> np.ndarray:
        """Corrected BTOs, us (NaN where absent or unusable)."""
        return self._array("bto_us")

    @property
    def bto_raw_us(self) -> np.ndarray:
        """Logged BTOs, us (NaN on the C channel)."""
        return self._array("bto_raw_us")

    @property
    def bfo_hz(self) -> np.ndarray:
        """BFOs, Hz."""
        return self._array("bfo_hz")

    @property
    def sigma_bto_us(self) -> np.ndarray:
        """1-sigma BTO noise, us (NaN where there is no BTO)."""
        return self._array("sigma_bto_us")

    @property
    def sigma_bfo_hz(self) -> np.ndarray:
        """1-sigma BFO noise, Hz."""
        return self._array("sigma_bfo_hz")

    # --- lookup and selection
    def by_name(self, name: str) -> Handshake:
        """The record called ``name``; ``KeyError`` (listing the names) if there is none."""
        try:
            return self._rows[self._index[name]]
        except KeyError:
            raise KeyError(f"no handshake named {name!r}; names: {', '.join(self.names)}") from None

    def arcs(self) -> HandshakeTable:
        """The arc-defining records (one per arc, BTO used), in arc order."""
        rows = sorted((h for h in self._rows if h.defines_arc and h.arc is not None), key=lambda h: h.arc or 0)
        return HandshakeTable(rows, self.source)

    def select(self, spec: str) -> HandshakeTable:
        """The records a selection spec names, in time order.

        Accepted specs (case and spacing are free; ``-``, en or em dash, or ``to`` for ranges):

        - ``all``;
        - ``arc 7``, ``arcs 2-7``, ``arcs 2,3,7`` (also ``arc7``): the arc-defining record of each arc
          (for arc 1 the 18:25:27 R600 log-on request);
        - ``pleter2016``, ``optimal-search`` or ``the six arcs of the optimal-search paper``:
          arcs 2-7 (19:41-00:19);
        - ``bto``: every record whose BTO is used;
        - ``bfo``: every record whose BFO is used (the call means included);
        - ``bfo-only`` or ``tas2015``: the six BFOs of the BFO-only latitude method
          (19:41, 20:41, 21:41, 22:41, 23:14, 00:11);
        - a time range ``18:25-18:29``: clock times ``HH:MM[:SS[.fff]]``, inclusive (an end without
          seconds runs to the end of its minute); a clock time before 12:00 is on 8 March;
        - a comma-separated list of names, e.g. ``arc2, call2314, 0019b``.

        Raises :class:`SelectionError` (a ``ValueError``) for anything else, or if a form matches nothing.
        """
        if not isinstance(spec, str):
            raise SelectionError(f"selection must be a string, not {type(spec).__name__}; {_VALID_FORMS}")
        key = _normalise(spec)
        if key == "all":
            return self
        if key in _OPTIMAL_SEARCH_ALIASES:
            return self._select_arcs(range(2, 8), spec)
        if key == "bto":
            return self._nonempty(HandshakeTable([h for h in self._rows if h.use_bto], self.source), spec)
        if key == "bfo":
            return self._nonempty(HandshakeTable([h for h in self._rows if h.use_bfo], self.source), spec)
        if key in _BFO_ONLY_ALIASES:
            return self._select_bfo_only(spec)
        m = _ARCS.match(key)
        if m:
            return self._select_arcs(_parse_arc_numbers(m.group(1), spec), spec)
        m = _TIME_RANGE.match(key)
        if m:
            return self._select_time_range(m.group(1), m.group(2), spec)
        return self._select_names(spec)

    def _nonempty(self, table: HandshakeTable, spec: str) -> HandshakeTable:
        if len(table) == 0:
            raise SelectionError(f"selection {spec!r} matches no record")
        return table

    def _select_arcs(self, numbers: Sequence[int] | range, spec: str) -> HandshakeTable:
        defining = {h.arc: h for h in self.arcs()}
        missing = [n for n in numbers if n not in defining]
        if missing:
            have = ", ".join(str(n) for n in sorted(a for a in defining if a is not None)) or "none"
            raise SelectionError(f"selection {spec!r}: no arc {', '.join(map(str, missing))} (arcs: {have})")
        return HandshakeTable([defining[n] for n in dict.fromkeys(numbers)], self.source)

    def _select_bfo_only(self, spec: str) -> HandshakeTable:
        usable = [h for h in self._rows if h.use_bfo]
        chosen: list[Handshake] = []
        for clock in BFO_ONLY_TIMES_UTC:
            t = parse_utc(clock)
            near = [h for h in usable if abs(h.time_s - t) <= _BFO_ONLY_TOLERANCE_S]
            if not near:
                raise SelectionError(f"selection {spec!r}: no usable BFO within {_BFO_ONLY_TOLERANCE_S:g} s of {clock}")
            chosen.append(min(near, key=lambda h: abs(h.time_s - t)))
        return HandshakeTable(list({h.name: h for h in chosen}.values()), self.source)

    def _select_time_range(self, start: str, end: str, spec: str) -> HandshakeTable:
        try:
            t0, t1 = parse_utc(start), parse_utc(end)
        except ValueError as exc:
            raise SelectionError(f"selection {spec!r}: {exc}; {_VALID_FORMS}") from None
        if t1 < t0:
            raise SelectionError(f"selection {spec!r}: the range ends before it starts")
        if end.count(":") == 1:
            t1 += 59.9995  # an end without seconds ("18:29") runs to the end of that minute
        return self._nonempty(HandshakeTable([h for h in self._rows if t0 <= h.time_s <= t1], self.source), spec)

    def _select_names(self, spec: str) -> HandshakeTable:
        names = [n.strip() for n in spec.split(",")]
        if not all(names):
            raise SelectionError(f"selection {spec!r} not understood; {_VALID_FORMS}")
        unknown = [n for n in names if n not in self._index]
        if unknown:
            raise SelectionError(
                f"selection {spec!r} not understood (unknown name {', '.join(map(repr, unknown))}); "
                f"{_VALID_FORMS}; names: {', '.join(self.names)}"
            )
        return HandshakeTable([self._rows[self._index[n]] for n in dict.fromkeys(names)], self.source)


_VALID_FORMS = (
    "valid forms: 'all', 'arc 7', 'arcs 2-7', 'arcs 2,3,7', 'pleter2016' / 'optimal-search' / "
    "'the six arcs of the optimal-search paper', 'bto', 'bfo', 'bfo-only' / 'tas2015', "
    "a time range 'HH:MM-HH:MM', or a comma list of names"
)
_ARCS = re.compile(r"^arcs?\s*(\d[\d\s,\-]*)$")
_TIME_RANGE = re.compile(r"^(\d{1,2}:\d{2}(?::\d{2}(?:\.\d+)?)?)-(\d{1,2}:\d{2}(?::\d{2}(?:\.\d+)?)?)$")
_OPTIMAL_SEARCH_ALIASES = frozenset(
    {
        "pleter2016",
        "pleter 2016",
        "pleter-2016",
        "pleter et al. 2016",
        "optimal-search",
        "optimal-search paper",
        "the optimal-search paper",
        "six arcs of the optimal-search paper",
        "the six arcs of the optimal-search paper",
        "the last six arcs",
    }
)
_BFO_ONLY_ALIASES = frozenset({"bfo-only", "bfo only", "tas2015", "tas 2015", "tas-2015", "the bfo-only method"})


def _normalise(spec: str) -> str:
    """Lower case, single spaces, any dash or `` to `` as a bare ``-``, and ``optimal search`` hyphenated."""
    s = " ".join(spec.strip().lower().split())
    s = re.sub(r"\s*(?:[\u2010-\u2015\u2212-]|\bto\b)\s*", "-", s)
    return s.replace("optimal search", "optimal-search")


def _parse_arc_numbers(text: str, spec: str) -> list[int]:
    out: list[int] = []
    for part in (p.strip() for p in text.split(",")):
        m = re.fullmatch(r"(\d+)(?:-(\d+))?", part)
        if not m:
            raise SelectionError(f"selection {spec!r}: bad arc list {text!r}; {_VALID_FORMS}")
        a = int(m.group(1))
        b = int(m.group(2)) if m.group(2) else a
        if b < a:
            raise SelectionError(f"selection {spec!r}: arc range {a}-{b} runs backwards")
        out.extend(range(a, b + 1))
    return out


# --- loading

_TRUE = frozenset({"true", "yes", "1"})
_FALSE = frozenset({"false", "no", "0"})


def default_handshakes_path() -> Path:
    """Path of the packaged table ``mh370nlp/data/handshakes.csv``."""
    return Path(str(resources.files("mh370nlp").joinpath("data", "handshakes.csv")))


class _RowParser:
    """Parse one data row's fields; every fault is a DataFileError naming the file, line and column."""

    def __init__(self, path: str, line: int, values: dict[str, str]):
        self.path, self.line, self.values = path, line, values

    def fail(self, column: str, fault: str) -> DataFileError:
        return DataFileError(self.path, f"line {self.line}: column {column}: {fault}")

    def text(self, column: str, *, required: bool = True) -> str:
        v = self.values[column].strip()
        if required and not v:
            raise self.fail(column, "empty")
        return v

    def optional_number(self, column: str) -> float | None:
        v = self.values[column].strip()
        if not v:
            return None
        try:
            x = float(v)
        except ValueError:
            raise self.fail(column, f"not a number: {v!r}") from None
        if not math.isfinite(x):
            raise self.fail(column, f"not a finite number: {v!r}")
        return x

    def number(self, column: str) -> float:
        x = self.optional_number(column)
        if x is None:
            raise self.fail(column, "empty, a number is required")
        return x

    def optional_integer(self, column: str, *, minimum: int = 0) -> int | None:
        v = self.values[column].strip()
        if not v:
            return None
        try:
            n = int(v)
        except ValueError:
            raise self.fail(column, f"not an integer: {v!r}") from None
        if n < minimum:
            raise self.fail(column, f"{n} is below {minimum}")
        return n

    def integer(self, column: str, *, minimum: int = 0) -> int:
        n = self.optional_integer(column, minimum=minimum)
        if n is None:
            raise self.fail(column, "empty, an integer is required")
        return n

    def boolean(self, column: str) -> bool:
        v = self.values[column].strip().lower()
        if v in _TRUE:
            return True
        if v in _FALSE:
            return False
        raise self.fail(column, f"not true/false: {self.values[column]!r}")


def _parse_row(p: _RowParser) -> Handshake:
    """One Handshake from one row, with the cross-column checks."""
    name = p.text("name")
    if any(c in name for c in ", \t"):
        raise p.fail("name", f"{name!r} may not contain commas or spaces")
    time_text = p.text("time_utc")
    try:
        time_s = parse_utc(time_text)
    except ValueError as exc:
        raise p.fail("time_utc", str(exc)) from None
    channel = p.text("channel")
    if channel not in CHANNELS:
        raise p.fail("channel", f"{channel!r} is not one of {', '.join(CHANNELS)}")
    h = Handshake(
        name=name,
        time_s=time_s,
        time_utc=format_utc(time_s),
        channel=channel,
        channel_name=p.text("channel_name"),
        channel_unit=p.integer("channel_unit"),
        message=p.text("message"),
        bto_raw_us=p.optional_number("bto_raw_us"),
        bto_us=p.optional_number("bto_us"),
        bto_correction=p.text("bto_correction", required=False),
        bfo_hz=p.number("bfo_hz"),
        sigma_bto_us=p.optional_number("sigma_bto_us"),
        sigma_bfo_hz=p.number("sigma_bfo_hz"),
        arc=p.optional_integer("arc", minimum=1),
        defines_arc=p.boolean("defines_arc"),
        use_bto=p.boolean("use_bto"),
        use_bfo=p.boolean("use_bfo"),
        n_bursts=p.integer("n_bursts", minimum=1),
        note=p.text("note", required=False),
    )
    if h.sigma_bfo_hz <= 0:
        raise p.fail("sigma_bfo_hz", f"must be positive, got {h.sigma_bfo_hz:g}")
    if h.channel == "C" and (h.bto_raw_us is not None or h.bto_us is not None):
        raise p.fail("bto_us", "the C channel has no BTO")
    if h.bto_us is not None and h.bto_raw_us is None:
        raise p.fail("bto_raw_us", "empty, but bto_us is given")
    if (h.bto_us is None) != (h.sigma_bto_us is None):
        raise p.fail("sigma_bto_us", "must be given exactly where bto_us is given")
    if h.sigma_bto_us is not None and h.sigma_bto_us <= 0:
        raise p.fail("sigma_bto_us", f"must be positive, got {h.sigma_bto_us:g}")
    if h.use_bto and h.bto_us is None:
        raise p.fail("use_bto", "true, but bto_us is empty")
    if (h.arc is not None) != h.use_bto:
        raise p.fail("arc", "must be given exactly where use_bto is true")
    if h.defines_arc and h.arc is None:
        raise p.fail("defines_arc", "true, but arc is empty")
    return h


def load_handshakes(path: str | Path | None = None) -> HandshakeTable:
    """Read a handshake table (default: the packaged ``mh370nlp/data/handshakes.csv``).

    The file is CSV with the columns :data:`COLUMNS` under a header line; lines starting with ``#``
    and blank lines are comments.  Times are ISO 8601 UTC or ``HH:MM:SS.fff`` clock times of the
    night; BTO in us, BFO in Hz.  Records come back sorted by time.

    Raises :class:`~mh370nlp.errors.DataFileError`, one line ``"<path>: line N: column X: fault"``,
    for a missing or unreadable file, a missing column, a malformed row or number, a duplicate name,
    inconsistent columns, or a second record defining the same arc.
    """
    if path is None:
        return _load_default()
    return _load(Path(path))


@lru_cache(maxsize=1)
def _load_default() -> HandshakeTable:
    return _load(default_handshakes_path())


def _load(path: Path) -> HandshakeTable:
    shown = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise DataFileError(shown, "no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DataFileError(shown, f"cannot read: {exc}") from None

    header: list[str] | None = None
    header_line = 0
    rows: list[Handshake] = []
    first_line: dict[str, int] = {}
    arc_line: dict[int, int] = {}
    for lineno, raw in enumerate(text.splitlines(), start=1):
        if not raw.strip() or raw.lstrip().startswith("#"):
            continue
        try:
            cells = next(csv.reader([raw], strict=True))
        except csv.Error as exc:
            raise DataFileError(shown, f"line {lineno}: malformed CSV: {exc}") from None
        if header is None:
            header = [c.strip() for c in cells]
            header_line = lineno
            missing = [c for c in COLUMNS if c not in header]
            if missing:
                raise DataFileError(shown, f"line {lineno}: header: missing column(s) {', '.join(missing)}")
            dup = sorted({c for c in header if header.count(c) > 1})
            if dup:
                raise DataFileError(shown, f"line {lineno}: header: repeated column(s) {', '.join(dup)}")
            continue
        if len(cells) != len(header):
            raise DataFileError(shown, f"line {lineno}: expected {len(header)} fields, found {len(cells)}")
        p = _RowParser(shown, lineno, dict(zip(header, cells, strict=True)))
        h = _parse_row(p)
        if h.name in first_line:
            raise p.fail("name", f"duplicate name {h.name!r} (first on line {first_line[h.name]})")
        first_line[h.name] = lineno
        if h.defines_arc and h.arc is not None:
            if h.arc in arc_line:
                raise p.fail("defines_arc", f"arc {h.arc} is already defined on line {arc_line[h.arc]}")
            arc_line[h.arc] = lineno
        rows.append(h)
    if header is None:
        raise DataFileError(shown, "no header line (the file is empty or all comments)")
    if not rows:
        raise DataFileError(shown, f"line {header_line}: header but no data rows")
    return HandshakeTable(rows, shown)
