"""Command-line interface: a thin layer over the Python API.

Every user error (bad file, wrong unit, time outside the ephemeris or the weather) is printed on one line as
``mh370nlp: error: <what>`` with exit status 2; a solver failure exits with 3.  No traceback for either.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings

from .. import __version__
from ..core.errors import Mh370Error, SolveError
from .options import OneLineParser, number, numbers

EXIT_USAGE = 2
EXIT_SOLVE_FAILED = 3


# ------------------------------------------------------------------------------------------ arcs
def cmd_arcs(args) -> int:
    from ..core.constants import FT_M
    from ..inputs.handshakes import load_handshakes
    from ..models import bto
    from ..models.satellite import ephemeris

    table = load_handshakes(args.handshakes)
    records = table.select(args.select) if args.select else table.arcs()
    eph = ephemeris(args.ephemeris)
    h_m = args.alt_ft * FT_M
    rows = []
    for hs in records:
        if hs.bto_us is None:
            continue
        for lat in args.lat:
            if args.branch == "both":
                lons = bto.arc_longitudes(hs.time_s, hs.bto_us, lat, h_m, eph=eph)
            else:
                lon = bto.arc_crossing(hs.time_s, hs.bto_us, lat, h_m, branch=args.branch, eph=eph)
                lons = [] if lon is None else [lon]
            for lon in lons or [None]:
                rows.append(
                    {
                        "time_utc": hs.time_utc,
                        "arc": hs.arc,
                        "bto_us": hs.bto_us,
                        "lat_deg": lat,
                        "lon_deg": None if lon is None else round(lon, 6),
                        "alt_ft": args.alt_ft,
                    }
                )
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    print(f"BTO arcs at {args.alt_ft:g} ft, ephemeris {eph.name}, bias {bto.BTO_BIAS_US:.0f} us; longitude (deg E)")
    header = f"{'arc':>3} {'time (UTC)':<24} {'BTO us':>7} " + " ".join(f"{f'{lat:g}°':>10}" for lat in args.lat)
    print(header)
    by_key: dict = {}
    for r in rows:
        by_key.setdefault((r["time_utc"], r["arc"], r["bto_us"]), {}).setdefault(r["lat_deg"], []).append(r["lon_deg"])
    for (t, arc, b), per_lat in by_key.items():
        cells = []
        for lat in args.lat:
            vals = [v for v in per_lat.get(lat, []) if v is not None]
            cells.append("/".join(f"{v:.3f}" for v in vals) if vals else "—")
        print(f"{arc if arc is not None else '':>3} {t:<24} {b:>7.0f} " + " ".join(f"{c:>10}" for c in cells))
    return 0


# ------------------------------------------------------------------------------------ the parser
def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(
        prog="mh370nlp",
        description="Reconstruct the last flight of MH370 from the Inmarsat log as a nonlinear program.",
    )
    p.add_argument("--version", action="version", version=f"mh370nlp {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    a = sub.add_parser(
        "arcs",
        help="longitudes where the BTO arcs cross given latitudes",
        description="For each arc of the handshake table, the longitude where it crosses each latitude "
        "(write negative latitudes with '=': --lat=-30,-34,-38).",
    )
    a.add_argument("--lat", type=numbers(-90.0, 90.0), required=True, help="latitudes, deg N, comma-separated")
    a.add_argument("--alt-ft", type=number(0.0, 50000.0), default=0.0, help="height of the arc surface, ft "
                   "(default 0; 0-50000)")  # fmt: skip
    a.add_argument("--json", action="store_true", help="print a JSON list instead of a table")
    a.add_argument("--select", default=None, help='handshakes to use, e.g. "arcs 2-7" (default: one per arc)')
    a.add_argument(
        "--branch",
        choices=("east", "west", "both"),
        default="east",
        help="which crossing: east of the sub-satellite point (the Indian Ocean side, default), west, or both",
    )
    a.add_argument("--ephemeris", choices=("table4", "poly"), default="table4", help="satellite ephemeris")
    a.add_argument("--handshakes", default=None, help="a handshake table CSV (default: the shipped table)")
    a.set_defaults(func=cmd_arcs)

    from .solve import add_solve_parser

    add_solve_parser(sub)

    from .sweep import add_sweep_parser

    add_sweep_parser(sub)

    from .bfolat import add_bfolat_parser

    add_bfolat_parser(sub)

    from .export import add_export_parser

    add_export_parser(sub)

    from .plot import add_plot_parser

    add_plot_parser(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    warnings.simplefilter("default")
    warnings.formatwarning = lambda msg, cat, *a, **k: f"mh370nlp: warning: {msg}\n"
    try:
        return int(args.func(args) or 0)
    except SolveError as exc:
        print(f"mh370nlp: solve failed: {exc}", file=sys.stderr)
        return EXIT_SOLVE_FAILED
    except Mh370Error as exc:
        print(f"mh370nlp: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("mh370nlp: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
