"""One row of a handshake table, parsed through a pydantic model: each column's type and plausible range, and
the checks across columns.  :func:`mh370nlp.inputs.handshakes.load_handshakes` feeds it the CSV's cells (text)
and names the file and line of a fault; the model names the column.

The ranges of the measured columns, and why (docs/data.md states them too):

* ``bto_us`` in [0, 50 000] us: a BTO the models can meet.  Over the ephemeris's span (16:00-00:50 UTC), an
  aircraft anywhere the satellite sees, from sea level to 50 000 ft, has a BTO of 4 376 to 44 591 us with the
  Ashton Table 3 bias; a negative BTO, or one of 1e300, is no aircraft (and only made the fit fail).
* ``bto_raw_us`` in [0, 100 000] us: as logged, so also the anomalous log-on acknowledges, tens of ms above
  their geometric BTO (51 700 and 49 660 us in the log; Holland 2017 corrects the latter by 4 x 7 820 us).
* ``bfo_hz`` in [-5 000, 5 000] Hz: the BFO model gives -500 to 794 Hz for an aircraft the satellite sees at up
  to 700 kt and 20 000 ft/min with the Table 5 bias; the aircraft's whole uplink Doppler at 700 kt, with no
  compensation at all, is under 2 kHz.  Beyond 5 kHz is no L-band burst of an aircraft.
* ``sigma_bto_us`` in [1, 10 000] us and ``sigma_bfo_hz`` in [0.1, 1 000] Hz: a 1-sigma noise far below the
  log's resolution (20 us, 1 Hz: a quantisation sigma of 5.8 us and 0.29 Hz) claims what the data cannot hold,
  and its square weighs a residual by 1e600 (1e-300 ended as an IPOPT failure); a sigma above a quarter of the
  whole range of the column makes the message say nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, Any

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, model_validator

from ..core.timebase import format_utc, parse_utc
from .fields import fault, range_text, within

CHANNELS: tuple[str, ...] = ("R1200", "R600", "C")
"""Channel kinds: R-channel at 1200 or 600 bit/s (these carry a BTO), and the C (voice) channel (BFO only)."""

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

RANGES: dict[str, tuple[dict[str, float], str]] = {
    "bto_raw_us": ({"ge": 0.0, "le": 100_000.0}, "us, a BTO as logged"),
    "bto_us": ({"ge": 0.0, "le": 50_000.0}, "us, the BTOs of an aircraft the satellite sees"),
    "bfo_hz": ({"ge": -5000.0, "le": 5000.0}, "Hz, the BFOs of an aircraft the satellite sees"),
    "sigma_bto_us": ({"ge": 1.0, "le": 10_000.0}, "us, a BTO noise the log can hold"),
    "sigma_bfo_hz": ({"ge": 0.1, "le": 1000.0}, "Hz, a BFO noise the log can hold"),
}
"""column -> (plausible range, what it is): the reasons are in this module's docstring and docs/data.md."""

_TRUE = frozenset({"true", "yes", "1"})
_FALSE = frozenset({"false", "no", "0"})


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


# ------------------------------------------------------------------------------- cells
def _text(required: bool):
    def parse(cell: Any) -> str:
        text = str(cell).strip()
        if required and not text:
            raise fault("empty")
        return text

    return BeforeValidator(parse)


def _number(required: bool, column: str | None = None):
    limits, what = RANGES[column] if column else ({}, "")

    def parse(cell: Any) -> float | None:
        text = str(cell).strip()
        if not text:
            if required:
                raise fault("empty, a number is required")
            return None
        try:
            x = float(text)
        except ValueError:
            raise fault(f"not a number: {text!r}") from None
        if not math.isfinite(x):
            raise fault(f"not a finite number: {text!r}")
        if limits and not within(x, limits):
            raise fault(f"{x:g} is outside {range_text(limits)} ({what})")
        return x

    return BeforeValidator(parse)


def _integer(required: bool, minimum: int):
    def parse(cell: Any) -> int | None:
        text = str(cell).strip()
        if not text:
            if required:
                raise fault("empty, an integer is required")
            return None
        try:
            n = int(text)
        except ValueError:
            raise fault(f"not an integer: {text!r}") from None
        if n < minimum:
            raise fault(f"{n} is below {minimum}")
        return n

    return BeforeValidator(parse)


def _boolean(cell: Any) -> bool:
    text = str(cell).strip().lower()
    if text in _TRUE:
        return True
    if text in _FALSE:
        return False
    raise fault(f"not true/false: {cell!r}")


def _name(cell: Any) -> str:
    name = str(cell).strip()
    if not name:
        raise fault("empty")
    if any(c in name for c in ", \t"):
        raise fault(f"{name!r} may not contain commas or spaces")
    return name


def _time(cell: Any) -> float:
    text = str(cell).strip()
    if not text:
        raise fault("empty")
    try:
        return parse_utc(text)
    except ValueError as exc:
        raise fault(str(exc)) from None


def _channel(cell: Any) -> str:
    text = str(cell).strip()
    if not text:
        raise fault("empty")
    if text not in CHANNELS:
        raise fault(f"{text!r} is not one of {', '.join(CHANNELS)}")
    return text


Flag = Annotated[bool, BeforeValidator(_boolean)]


class HandshakeRow(BaseModel):
    """The cells of one data row, each parsed and checked; :attr:`handshake` is the record it makes."""

    model_config = ConfigDict(frozen=True, extra="ignore")

    name: Annotated[str, BeforeValidator(_name)]
    time_s: Annotated[float, BeforeValidator(_time)] = Field(validation_alias="time_utc")
    channel: Annotated[str, BeforeValidator(_channel)]
    channel_name: Annotated[str, _text(True)]
    channel_unit: Annotated[int, _integer(True, 0)]
    message: Annotated[str, _text(True)]
    bto_raw_us: Annotated[float | None, _number(False, "bto_raw_us")]
    bto_us: Annotated[float | None, _number(False, "bto_us")]
    bto_correction: Annotated[str, _text(False)]
    bfo_hz: Annotated[float, _number(True, "bfo_hz")]
    sigma_bto_us: Annotated[float | None, _number(False, "sigma_bto_us")]
    sigma_bfo_hz: Annotated[float, _number(True, "sigma_bfo_hz")]
    arc: Annotated[int | None, _integer(False, 1)]
    defines_arc: Flag
    use_bto: Flag
    use_bfo: Flag
    n_bursts: Annotated[int, _integer(True, 1)]
    note: Annotated[str, _text(False)]

    @model_validator(mode="after")
    def _consistent(self):
        if self.channel == "C" and (self.bto_raw_us is not None or self.bto_us is not None):
            raise fault("the C channel has no BTO", "bto_us")
        if self.bto_us is not None and self.bto_raw_us is None:
            raise fault("empty, but bto_us is given", "bto_raw_us")
        if (self.bto_us is None) != (self.sigma_bto_us is None):
            raise fault("must be given exactly where bto_us is given", "sigma_bto_us")
        if self.use_bto and self.bto_us is None:
            raise fault("true, but bto_us is empty", "use_bto")
        if (self.arc is not None) != self.use_bto:
            raise fault("must be given exactly where use_bto is true", "arc")
        if self.defines_arc and self.arc is None:
            raise fault("true, but arc is empty", "defines_arc")
        return self

    @property
    def handshake(self) -> Handshake:
        """The :class:`Handshake` of this row."""
        return Handshake(time_utc=format_utc(self.time_s), **self.model_dump())
