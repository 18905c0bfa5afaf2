"""``mh370nlp bfo-latitude``: the BFO-only latitude reconstruction (Tas 2015), a table and the JSON document.

Every input fault is one line ``mh370nlp: error: ...`` with exit status 2: the value checks raise
:class:`~mh370nlp.bfolat.BfoLatitudeError` (an :class:`~mh370nlp.errors.Mh370Error`), and argparse's own errors
inside this subcommand (a missing value, an unknown option) are printed on one line too.
"""

from __future__ import annotations

import argparse
import math
import sys

from ..core.errors import Mh370Error

EXIT_USAGE = 2


def _number(text: str, what: str) -> float:
    try:
        v = float(text)
    except (TypeError, ValueError):
        v = math.nan
    if not math.isfinite(v):
        from ..bfolat.method import BfoLatitudeError

        raise BfoLatitudeError(f"{what}: expected a number, got {text!r}")
    return v


def parse_lat0(text: str) -> list[float]:
    """``"0,0.4,0.8"`` -> [0.0, 0.4, 0.8], each within [-90, 90]; :class:`BfoLatitudeError` otherwise."""
    from ..bfolat.method import BfoLatitudeError

    parts = [p.strip() for p in str(text).split(",")]
    if not parts or any(p == "" for p in parts):
        raise BfoLatitudeError(f"--lat0: expected comma-separated latitudes in deg N, got {text!r}")
    lats = [_number(p, "--lat0") for p in parts]
    for v in lats:
        if not -90.0 <= v <= 90.0:
            raise BfoLatitudeError(f"--lat0: latitude {v:g} deg is outside [-90, 90]")
    return lats


def cmd_bfo_latitude(args) -> int:
    from ..bfolat.method import BfoLatitudeError, bfo_latitude
    from ..core.constants import FT_M
    from ..core.timebase import parse_utc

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


def _one_line_error(parser: argparse.ArgumentParser):
    def error(message: str):
        print(f"mh370nlp: error: {parser.prog.split()[-1]}: {message}", file=sys.stderr)
        raise SystemExit(EXIT_USAGE)

    return error


def add_bfolat_parser(sub) -> None:
    """Register ``bfo-latitude`` on an ``add_subparsers()`` object (as :func:`cli_solve.add_solve_parser`)."""
    from ..bfolat.method import D_FITS, METHODS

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
    b.add_argument("--ephemeris", choices=("table4", "poly"), default="table4", help="satellite ephemeris")
    b.add_argument("--t-end", default=None, help="end of the integration, HH:MM[:SS] UTC (default 00:19:29)")
    b.add_argument("-o", "--output", default=None, metavar="out/bfo_latitude.json", help="write the JSON here")
    b.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
    b.error = _one_line_error(b)
    b.set_defaults(func=cmd_bfo_latitude)


def main(argv: list[str] | None = None) -> int:
    """Standalone entry (``python -m mh370nlp.cli_bfolat ...``), the same behaviour as ``mh370nlp bfo-latitude``."""
    p = argparse.ArgumentParser(prog="mh370nlp")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    add_bfolat_parser(sub)
    try:
        args = p.parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    try:
        return int(args.func(args) or 0)
    except Mh370Error as exc:
        print(f"mh370nlp: error: {exc}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
