"""Export results to GIS formats: GeoJSON (RFC 7946), KML 2.2 (Google Earth) and a flat CSV.

Inputs are the documents this package writes: a solution JSON (``mh370nlp solve -o``, kind
``mh370nlp.solution``), a sweep folder or its ``summary.json`` (kind ``mh370nlp.sweep``; the 7th-arc end-point
polygon of ``endpoints.geojson`` is added when the file is there) and a BFO-latitude JSON (kind
``mh370nlp.bfo_latitude``).  Coordinates are WGS-84 longitude/latitude in degrees (longitude first, as RFC 7946
and KML require); an altitude, where given, is ``alt_ft`` converted to metres (KML ``altitudeMode`` absolute,
i.e. above sea level).  Every fault in the input raises :class:`~mh370nlp.errors.Mh370Error` with one line
naming the file.  Files are written atomically.
"""

from __future__ import annotations

import csv
import io
import json
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..core.constants import FT_M
from ..core.errors import Mh370Error
from ..results.documents import BFOLAT_KIND, SOLUTION_KIND, SWEEP_KIND, read_result

FORMATS = ("geojson", "kml", "csv")
SUFFIXES = {".geojson": "geojson", ".json": "geojson", ".kml": "kml", ".csv": "csv"}
KML_NS = "http://www.opengis.net/kml/2.2"

KINDS = {SOLUTION_KIND: "solution", SWEEP_KIND: "sweep", BFOLAT_KIND: "bfo_latitude"}

SOLUTION_CSV_COLUMNS = (
    "solution_index",
    "epsilon_km",
    "ttt_min",
    "tk_deg",
    "mach|tas_kt",  # placeholder: replaced by the speed column(s) the solutions carry
    "fl",
    "name",
    "time_utc",
    "lat_deg",
    "lon_deg",
    "alt_ft",
    "gs_kt",
    "track_deg",
    "bto_residual_us",
    "arc_distance_km",
    "bfo_residual_hz",
    "fuel_kg",
)
BFOLAT_CSV_COLUMNS = (
    "run_index",
    "lat0_deg",
    "lon0_deg",
    "bfo_bias_hz",
    "name",
    "time_utc",
    "t_rel_s",
    "lat_deg",
    "lon_deg",
    "v_lat_kt",
    "lat_err_deg",
    "lat_sigma_bfo_deg",
    "bfo_hz",
    "bfo_used",
    "bto_us",
)
_SPEED_KEYS = ("mach", "tas_kt")


@dataclass
class ExportInput:
    """What was read: ``kind`` is ``solution``, ``sweep`` or ``bfo_latitude``; ``solutions`` the solution
    documents (one for a solution file), ``runs`` the BFO-latitude runs, ``endpoints`` the sweep's
    endpoints.geojson (or None)."""

    kind: str
    source: Path
    solutions: list[dict[str, Any]] = field(default_factory=list)
    runs: list[dict[str, Any]] = field(default_factory=list)
    endpoints: dict[str, Any] | None = None
    name: str = ""


# ------------------------------------------------------------------------------------- reading
def load_input(path: str | Path) -> ExportInput:
    """Read a solution JSON, a sweep folder (or its summary.json) or a BFO-latitude JSON, checked against its
    schema (:func:`mh370nlp.results.documents.read_result`)."""
    res = read_result(path)
    return ExportInput(
        KINDS[res.kind],
        res.path,
        solutions=res.solutions,
        runs=list(res.doc.get("runs", [])) if res.kind == BFOLAT_KIND else [],
        endpoints=res.endpoints,
        name=res.name,
    )


# ------------------------------------------------------------------------------------- helpers
def _lon(lon: float) -> float:
    """Longitude into [-180, 180]."""
    lon = float(lon)
    return lon if -180.0 <= lon <= 180.0 else ((lon + 180.0) % 360.0) - 180.0


def _finite(*vals) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in vals)


def _xy(p: dict[str, Any]) -> list[float] | None:
    lat, lon = p.get("lat_deg"), p.get("lon_deg")
    if not _finite(lat, lon):
        return None
    return [round(_lon(lon), 7), round(float(lat), 7)]


def _xyz(p: dict[str, Any]) -> list[float] | None:
    xy = _xy(p)
    if xy is None:
        return None
    alt = p.get("alt_ft")
    return xy + [round(float(alt) * FT_M, 1)] if _finite(alt) else xy


def _line(points: list[dict[str, Any]], with_alt: bool = True) -> list[list[float]]:
    """Coordinates of a line: all 3-D when every point has an altitude, else all 2-D (never mixed)."""
    coords = [(_xyz if with_alt else _xy)(p) for p in points]
    coords = [c for c in coords if c is not None]
    if coords and any(len(c) == 2 for c in coords):
        coords = [c[:2] for c in coords]
    return coords


def speed_key(sol: dict[str, Any]) -> str:
    p = sol.get("parameters", {})
    return "mach" if "mach" in p else "tas_kt"


def _solution_props(k: int, sol: dict[str, Any]) -> dict[str, Any]:
    p = sol["parameters"]
    props: dict[str, Any] = {"solution_index": k, "epsilon_km": sol["epsilon_km"]}
    for key in ("ttt_min", "tk_deg", *_SPEED_KEYS, "fl", "turn_direction"):
        if key in p:  # prefixed: a handshake's own mach/tas_kt must not hide the fitted parameter
            props[f"param_{key}"] = p[key]
    props["problem"] = sol.get("problem", {}).get("name")
    return props


def _solution_label(k: int, sol: dict[str, Any]) -> str:
    p = sol["parameters"]
    sk = speed_key(sol)
    speed = f"M{p[sk]:.3f}" if sk == "mach" else f"{p.get(sk, float('nan')):.0f} kt"
    return (
        f"solution {k}: eps {sol['epsilon_km']:.2f} km, ttt {p['ttt_min']:.2f} min, tk {p['tk_deg']:.2f} deg, "
        f"{speed}, FL{p['fl']:.0f}"
    )


def _feature(geometry: dict[str, Any], props: dict[str, Any]) -> dict[str, Any]:
    return {"type": "Feature", "geometry": geometry, "properties": props}


# ------------------------------------------------------------------------------------- GeoJSON
def to_geojson(inp: ExportInput) -> dict[str, Any]:
    """An RFC 7946 FeatureCollection (no ``crs``; lon, lat[, alt m]).  Per solution: the trajectory
    (LineString), a Point per handshake, the end point E and the glide locus (LineString); for a sweep the
    end-point polygon of endpoints.geojson; for a BFO-latitude file a LineString and handshake Points per run.
    Each feature's ``properties.feature`` says what it is; every solution feature carries ``solution_index``,
    ``epsilon_km``, ``problem`` and the fitted parameters as ``param_<name>`` (``param_ttt_min``, ``param_mach``
    or ``param_tas_kt``, ``param_fl``, ...); handshake and end-point features add their own fields as written in
    the solution (``time_utc``, ``bto_residual_us``, ``arc_distance_km``, ``bfo_residual_hz``, ...)."""
    feats: list[dict[str, Any]] = []
    for k, sol in enumerate(inp.solutions):
        base = _solution_props(k, sol)
        coords = _line(sol["trajectory"])
        if len(coords) >= 2:
            feats.append(_feature({"type": "LineString", "coordinates": coords}, {"feature": "trajectory", **base}))
        for h in sol["handshakes"]:
            c = _xyz(h)
            if c is not None:
                props = {"feature": "handshake", **base, **{key: v for key, v in h.items()}}
                feats.append(_feature({"type": "Point", "coordinates": c}, props))
        e = sol["end_point"]
        c = _xyz(e)
        if c is not None:
            feats.append(_feature({"type": "Point", "coordinates": c}, {"feature": "end_point", **base, **e}))
        locus = _line(sol.get("glide_locus") or [], with_alt=False)
        if len(locus) >= 2:
            rates = [g["turn_rate_deg_s"] for g in sol["glide_locus"]]
            props = {"feature": "glide_locus", **base, "turn_rate_min_deg_s": min(rates),
                     "turn_rate_max_deg_s": max(rates)}  # fmt: skip
            feats.append(_feature({"type": "LineString", "coordinates": locus}, props))
    for f in _spread_features(inp):
        feats.append(f)
    for k, run in enumerate(inp.runs):
        base = {"run_index": k, "lat0_deg": run["lat0_deg"], "lon0_deg": run["lon0_deg"],
                "bfo_bias_hz": run["bfo_bias_hz"]}  # fmt: skip
        coords = _line(run.get("series") or run["handshakes"], with_alt=False)
        if len(coords) >= 2:
            feats.append(_feature({"type": "LineString", "coordinates": coords}, {"feature": "bfo_path", **base}))
        for h in run["handshakes"]:
            c = _xy(h)
            if c is not None:
                feats.append(_feature({"type": "Point", "coordinates": c}, {"feature": "handshake", **base, **h}))
    return {"type": "FeatureCollection", "features": feats}


def _spread_features(inp: ExportInput) -> list[dict[str, Any]]:
    out = []
    for f in (inp.endpoints or {}).get("features", []):
        g = f.get("geometry") or {}
        if g.get("type") in ("Polygon", "MultiPolygon"):
            props = dict(f.get("properties") or {})
            props["feature"] = "endpoint_spread"
            out.append(_feature(g, props))
    return out


# ------------------------------------------------------------------------------------- KML
def _k(tag: str) -> str:
    return tag  # unqualified; the root's xmlns puts every element in the KML namespace


def _sub(parent: ET.Element, tag: str, text: Any = None, **attrib) -> ET.Element:
    el = ET.SubElement(parent, _k(tag), attrib)
    if text is not None:
        el.text = str(text)
    return el


def _kml_coords(coords: list[list[float]]) -> str:
    return " ".join(",".join(repr(v) for v in c) for c in coords)


def _fmt(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.6g}" if abs(v) < 1e5 else f"{v:.1f}"
    return str(v)


def _extended(pm: ET.Element, props: dict[str, Any]) -> None:
    ext = _sub(pm, "ExtendedData")
    for key, v in props.items():
        if isinstance(v, (dict, list)):
            continue
        d = _sub(ext, "Data", name=str(key))
        _sub(d, "value", "" if v is None else v)


def _style(doc: ET.Element, sid: str, *, icon_color=None, scale=None, icon=None, line_color=None, width=None,
           poly_color=None) -> None:  # fmt: skip
    st = _sub(doc, "Style", id=sid)
    if icon_color or icon:
        ist = _sub(st, "IconStyle")
        if icon_color:
            _sub(ist, "color", icon_color)
        if scale:
            _sub(ist, "scale", scale)
        if icon:
            _sub(_sub(ist, "Icon"), "href", icon)
    if line_color:
        ls = _sub(st, "LineStyle")
        _sub(ls, "color", line_color)
        _sub(ls, "width", width or 2)
    if poly_color:
        ps = _sub(st, "PolyStyle")
        _sub(ps, "color", poly_color)


_DOT = "http://maps.google.com/mapfiles/kml/shapes/placemark_circle.png"
_STAR = "http://maps.google.com/mapfiles/kml/shapes/star.png"


def _point_placemark(parent, name, coord, style, props, when=None, description=None) -> ET.Element:
    pm = _sub(parent, "Placemark")
    _sub(pm, "name", name)
    if description:
        _sub(pm, "description", description)
    if when:
        _sub(_sub(pm, "TimeStamp"), "when", when)
    _sub(pm, "styleUrl", f"#{style}")
    _extended(pm, props)
    pt = _sub(pm, "Point")
    if len(coord) == 3:
        _sub(pt, "altitudeMode", "absolute")
    _sub(pt, "coordinates", _kml_coords([coord]))
    return pm


def _line_placemark(parent, name, coords, style, props=None) -> ET.Element:
    pm = _sub(parent, "Placemark")
    _sub(pm, "name", name)
    _sub(pm, "styleUrl", f"#{style}")
    if props:
        _extended(pm, props)
    ls = _sub(pm, "LineString")
    _sub(ls, "tessellate", 1)
    if coords and len(coords[0]) == 3:
        _sub(ls, "altitudeMode", "absolute")
    _sub(ls, "coordinates", _kml_coords(coords))
    return pm


def to_kml(inp: ExportInput) -> str:
    """A KML 2.2 document: a Folder per solution (or BFO-latitude run) with a Placemark per handshake, the
    path as a LineString (altitudeMode absolute when altitudes are given), a Placemark for the end point E and
    the glide locus; for a sweep a Folder with the end-point polygon.  Fitted parameters appear in
    ExtendedData as ``param_<name>`` (e.g. ``param_mach``) beside the handshake's own values."""
    root = ET.Element("kml", xmlns=KML_NS)
    doc = _sub(root, "Document")
    _sub(doc, "name", f"mh370nlp {inp.kind}: {inp.name or inp.source.name}")
    _sub(doc, "description", f"exported from {inp.source}")
    _style(doc, "handshake", icon_color="ff00ffff", scale=0.8, icon=_DOT)
    _style(doc, "handshake-unused", icon_color="ffaaaaaa", scale=0.6, icon=_DOT)
    _style(doc, "endpoint", icon_color="ff0000ff", scale=1.2, icon=_STAR)
    _style(doc, "path", line_color="ff0000ff", width=3)
    _style(doc, "glide", line_color="ff00a5ff", width=2)
    _style(doc, "spread", line_color="ffff00ff", width=2, poly_color="40ff00ff")
    for k, sol in enumerate(inp.solutions):
        base = _solution_props(k, sol)
        folder = _sub(doc, "Folder")
        _sub(folder, "name", _solution_label(k, sol))
        _extended(folder, base)
        coords = _line(sol["trajectory"])
        if len(coords) >= 2:
            _line_placemark(folder, f"path (solution {k})", coords, "path", base)
        for h in sol["handshakes"]:
            c = _xyz(h)
            if c is None:
                continue
            desc = (
                f"{h['time_utc']}: BTO residual {_fmt(h.get('bto_residual_us'))} us, "
                f"arc distance {_fmt(h.get('arc_distance_km'))} km, BFO residual {_fmt(h.get('bfo_residual_hz'))} Hz"
            )
            style = "handshake" if h.get("used_in_fit", True) else "handshake-unused"
            _point_placemark(folder, h["name"], c, style, {**base, **h}, when=h.get("time_utc"), description=desc)
        e = sol["end_point"]
        c = _xyz(e)
        if c is not None:
            _point_placemark(folder, f"E (solution {k})", c, "endpoint", {**base, **e}, when=e.get("time_utc"),
                             description=f"end point {e['lat_deg']:.3f} N, {e['lon_deg']:.3f} E")  # fmt: skip
        locus = _line(sol.get("glide_locus") or [], with_alt=False)
        if len(locus) >= 2:
            _line_placemark(folder, f"glide locus (solution {k})", locus, "glide")
    spread = _spread_features(inp)
    if spread:
        folder = _sub(doc, "Folder")
        _sub(folder, "name", "7th-arc end-point spread")
        for f in spread:
            g = f["geometry"]
            polys = [g["coordinates"]] if g["type"] == "Polygon" else g["coordinates"]
            for rings in polys:
                pm = _sub(folder, "Placemark")
                _sub(pm, "name", "end-point spread")
                _sub(pm, "styleUrl", "#spread")
                _extended(pm, f["properties"])
                poly = _sub(pm, "Polygon")
                _sub(poly, "tessellate", 1)
                for i, ring in enumerate(rings):
                    b = _sub(poly, "outerBoundaryIs" if i == 0 else "innerBoundaryIs")
                    _sub(_sub(b, "LinearRing"), "coordinates", _kml_coords([[float(v) for v in c[:2]] for c in ring]))
    for k, run in enumerate(inp.runs):
        base = {"run_index": k, "lat0_deg": run["lat0_deg"], "lon0_deg": run["lon0_deg"],
                "bfo_bias_hz": run["bfo_bias_hz"]}  # fmt: skip
        folder = _sub(doc, "Folder")
        _sub(folder, "name", f"run {k}: lat0 {run['lat0_deg']:g} deg, lon0 {run['lon0_deg']:g} deg")
        _extended(folder, base)
        coords = _line(run.get("series") or run["handshakes"], with_alt=False)
        if len(coords) >= 2:
            _line_placemark(folder, f"BFO latitude path (run {k})", coords, "path", base)
        for h in run["handshakes"]:
            c = _xy(h)
            if c is not None:
                _point_placemark(folder, h["name"], c, "handshake", {**base, **h}, when=h.get("time_utc"))
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


# ------------------------------------------------------------------------------------- CSV
def csv_columns(inp: ExportInput) -> list[str]:
    if inp.kind == "bfo_latitude":
        return list(BFOLAT_CSV_COLUMNS)
    speeds = [s for s in _SPEED_KEYS if any(s in sol["parameters"] for sol in inp.solutions)] or ["mach"]
    cols: list[str] = []
    for c in SOLUTION_CSV_COLUMNS:
        cols.extend(speeds if c == "mach|tas_kt" else [c])
    return cols


def csv_rows(inp: ExportInput) -> list[dict[str, Any]]:
    rows = []
    for k, sol in enumerate(inp.solutions):
        p = sol["parameters"]
        head = {"solution_index": k, "epsilon_km": sol["epsilon_km"]}
        head.update({key: p.get(key) for key in ("ttt_min", "tk_deg", *_SPEED_KEYS, "fl")})
        for h in sol["handshakes"]:
            rows.append({**h, **head})  # the parameters' mach/tas_kt, not the handshake's
    for k, run in enumerate(inp.runs):
        head = {"run_index": k, "lat0_deg": run["lat0_deg"], "lon0_deg": run["lon0_deg"],
                "bfo_bias_hz": run["bfo_bias_hz"]}  # fmt: skip
        for h in run["handshakes"]:
            rows.append({**h, **head})
    return rows


def to_csv(inp: ExportInput) -> str:
    """One row per handshake per solution (or per BFO-latitude run); empty cells for missing values."""
    cols = csv_columns(inp)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in csv_rows(inp):
        w.writerow(["" if r.get(c) is None else (repr(r[c]) if isinstance(r[c], float) else r[c]) for c in cols])
    return buf.getvalue()


# ------------------------------------------------------------------------------------- top level
def infer_format(output: str | Path | None, fmt: str | None = None) -> str:
    """The format asked for, or the one the output's suffix names (.geojson/.json, .kml, .csv)."""
    if fmt is not None:
        if fmt not in FORMATS:
            raise Mh370Error(f"unknown export format {fmt!r}; choose one of {', '.join(FORMATS)}")
        return fmt
    suffix = Path(output).suffix.lower() if output else ""
    if suffix not in SUFFIXES:
        raise Mh370Error(f"{output}: cannot tell the format from the suffix; give --format {'|'.join(FORMATS)}")
    return SUFFIXES[suffix]


def render(inp: ExportInput, fmt: str) -> str:
    """The text of ``inp`` in ``fmt`` (geojson, kml or csv)."""
    fmt = infer_format(None, fmt)
    if fmt == "geojson":
        try:
            return json.dumps(to_geojson(inp), indent=1, allow_nan=False) + "\n"
        except ValueError as exc:
            raise Mh370Error(f"{inp.source}: cannot write GeoJSON: {exc}") from None
    if fmt == "kml":
        return to_kml(inp)
    return to_csv(inp)


def export(path: str | Path, output: str | Path, fmt: str | None = None) -> Path:
    """Read ``path`` (solution JSON, sweep folder/summary.json or BFO-latitude JSON), write it to ``output``
    as ``fmt`` (default: from the suffix of ``output``) atomically, and return the path written."""
    from ..results.io import atomic_write_text

    fmt = infer_format(output, fmt)
    text = render(load_input(path), fmt)
    return atomic_write_text(output, text)


__all__ = [
    "BFOLAT_CSV_COLUMNS",
    "FORMATS",
    "KML_NS",
    "ExportInput",
    "csv_columns",
    "export",
    "infer_format",
    "load_input",
    "render",
    "to_csv",
    "to_geojson",
    "to_kml",
]
