"""Export of results to GeoJSON (:mod:`.geojson`), KML (:mod:`.kml`) and CSV (:mod:`.csv`); :func:`export` reads a
result file and writes one of them (:mod:`.formats`)."""

from .csv import BFOLAT_CSV_COLUMNS, SOLUTION_CSV_COLUMNS, csv_columns, csv_rows, to_csv
from .formats import FORMATS, SUFFIXES, export, infer_format, render
from .geojson import to_geojson
from .kml import KML_NS, to_kml

__all__ = [
    "BFOLAT_CSV_COLUMNS",
    "FORMATS",
    "KML_NS",
    "SOLUTION_CSV_COLUMNS",
    "SUFFIXES",
    "csv_columns",
    "csv_rows",
    "export",
    "infer_format",
    "render",
    "to_csv",
    "to_geojson",
    "to_kml",
]
