"""``mh370nlp bfo-latitude``: the BFO-only latitude reconstruction (Tas 2015), a table and the JSON document.

Every input fault is one line ``mh370nlp: error: ...`` with exit status 2: the value checks raise
:class:`~mh370nlp.bfolat.BfoLatitudeError` (an :class:`~mh370nlp.core.errors.Mh370Error`); a bad ``-o`` is refused
before the integration starts.
"""

from __future__ import annotations

import argparse
import math

from ..bfolat import D_FITS, METHODS, BfoLatitudeError, bfo_latitude
from ..core.constants import FT_M
from ..core.timebase import parse_utc
from ..models.satellite import EPHEMERIDES
from ..results.io import check_output_path


def _number(text: str, what: str) -> float:
    try:
        v = float(text)
    except (TypeError, ValueError):
        v = math.nan
    if not math.isfinite(v):
        raise BfoLatitudeError(f"{what}: expected a number, got {text!r}")
    return v


def parse_lat0(text: str) -> list[float]:
    """``"0,0.4,0.8"`` -> [0.0, 0.4, 0.8], each within [-90, 90]; :class:`BfoLatitudeError` otherwise."""
    parts = [p.strip() for p in str(text).split(",")]
    if not parts or any(p == "" for p in parts):
        raise BfoLatitudeError(f"--lat0: expected comma-separated latitudes in deg N, got {text!r}")
    lats = [_number(p, "--lat0") for p in parts]
    for v in lats:
        if not -90.0 <= v <= 90.0:
            raise BfoLatitudeError(f"--lat0: latitude {v:g} deg is outside [-90, 90]")
    return lats


def cmd_bfo_latitude(args: argparse.Namespace) -> int:
    lat0 = parse_lat0(args.lat0)
    lon0 = _number(args.lon0, "--lon0")
    bias = _number(args.bfo_bias, "--bfo-bias")
    dt = _number(args.dt_s, "--dt-s")
    if dt <= 0:
        raise BfoLatitudeError(f"--dt-s: the step must be positive, got {args.dt_s!r}")
    alt_ft = _number(args.alt_ft, "--alt-ft")
    t_end = None
    if args.t_end:
        try:
            t_end = parse_utc(args.t_end)
        except ValueError as exc:
            raise BfoLatitudeError(f"--t-end: {exc}") from None
    if args.output:
        check_output_path(args.output)
    res = bfo_latitude(
        lat0,
        lon0,
        bias,
        dt,
        h_m=alt_ft * FT_M,
        method=args.method,
        d_fit=args.d_fit,
        eph=args.ephemeris,
        t_end_s=t_end,
    )
    if not args.quiet:
        print(res)
    if args.output:
        path = res.write(args.output)
        if not args.quiet:
            print(f"wrote {path}")
    return 0


def add_bfolat_parser(sub) -> None:
    b = sub.add_parser(
        "bfo-latitude",
        help="BFO-only latitude reconstruction (Tas 2015): lat(t), v_lat, arc longitudes, error budget",
        description="Integrate Tas's p_z equation from the six BFOs (19:41-00:11) for each start latitude at "
        "lon0; print the handshake table and optionally write the JSON (schema bfo_latitude.schema.json). "
        "Write negative values with '=': --lat0=-0.4,0,0.4.",
    )
    b.add_argument("--lat0", default="0,0.4,0.8", help="start latitudes at 19:41, deg N, comma-separated "
                   "(default 0,0.4,0.8)")  # fmt: skip
    b.add_argument("--lon0", default="94", help="start longitude, deg E (default 94)")
    b.add_argument("--bfo-bias", default="150", metavar="HZ", help="BFO bias, Hz (default 150)")
    b.add_argument("--dt-s", default="60", metavar="S", help="integration step, s (default 60)")
    b.add_argument("--alt-ft", default="35000", help="aircraft height, ft (default 35000 = 10668 m)")
    b.add_argument(
        "--method",
        choices=METHODS,
        default="rk4",
        help="integrator: rk4 (default; step-converged at 60 s) or euler (the method's own)",
    )
    b.add_argument("--d-fit", choices=D_FITS, default="poly3", help="smooth fit of D(t) (default poly3)")
    b.add_argument("--ephemeris", choices=EPHEMERIDES, default="table4", help="satellite ephemeris")
    b.add_argument("--t-end", default=None, help="end of the integration, HH:MM[:SS] UTC (default 00:19:29)")
    b.add_argument("-o", "--output", default=None, metavar="out/bfo_latitude.json", help="write the JSON here")
    b.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
    b.set_defaults(func=cmd_bfo_latitude)
