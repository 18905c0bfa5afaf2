"""``mh370nlp arcs``: the longitudes where the BTO arcs cross given latitudes, as a table or JSON."""

from __future__ import annotations

import argparse
import json

from .options import number, numbers


def arc_rows(args: argparse.Namespace) -> list[dict]:
    """One row per handshake with a BTO and latitude (and crossing, with ``--branch both``)."""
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
    return rows


def format_arcs(rows: list[dict], lats: list[float], alt_ft: float, eph_name: str) -> str:
    """The table: one line per arc, a column per latitude (``a/b`` for two crossings, ``—`` for none)."""
    from ..models import bto

    out = [
        f"BTO arcs at {alt_ft:g} ft, ephemeris {eph_name}, bias {bto.BTO_BIAS_US:.0f} us; longitude (deg E)",
        f"{'arc':>3} {'time (UTC)':<24} {'BTO us':>7} " + " ".join(f"{f'{lat:g}°':>10}" for lat in lats),
    ]
    by_key: dict = {}
    for r in rows:
        by_key.setdefault((r["time_utc"], r["arc"], r["bto_us"]), {}).setdefault(r["lat_deg"], []).append(r["lon_deg"])
    for (t, arc, b), per_lat in by_key.items():
        cells = []
        for lat in lats:
            vals = [v for v in per_lat.get(lat, []) if v is not None]
            cells.append("/".join(f"{v:.3f}" for v in vals) if vals else "—")
        out.append(f"{arc if arc is not None else '':>3} {t:<24} {b:>7.0f} " + " ".join(f"{c:>10}" for c in cells))
    return "\n".join(out)


def cmd_arcs(args: argparse.Namespace) -> int:
    rows = arc_rows(args)
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        from ..models.satellite import ephemeris

        print(format_arcs(rows, args.lat, args.alt_ft, ephemeris(args.ephemeris).name))
    return 0


def add_arcs_parser(sub) -> None:
    a = sub.add_parser(
        "arcs",
        help="longitudes where the BTO arcs cross given latitudes",
        description="For each arc of the handshake table, the longitude where it crosses each latitude "
        "(write negative latitudes with '=': --lat=-30,-34,-38).",
    )
    a.add_argument("--lat", type=numbers(-90.0, 90.0), required=True, help="latitudes, deg N, comma-separated")
    a.add_argument(
        "--alt-ft", type=number(0.0, 50000.0), default=0.0, help="height of the arc surface, ft (default 0; 0-50000)"
    )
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
