"""Tests of the handshake table (mh370nlp/data/handshakes.csv) and of mh370nlp.inputs.handshakes.

The typed-in table is checked value by value against the SU log CSVs and Ashton et al. 2015 Table 6 in
``data/raw`` (the project's copy of the public sources, each with its PROVENANCE note).
"""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

import numpy as np
import pytest

from mh370nlp.core.constants import BTO_R600_OFFSET_US
from mh370nlp.core.errors import DataFileError, Mh370Error
from mh370nlp.core.timebase import format_utc, parse_utc
from mh370nlp.inputs.handshakes import (
    Handshake,
    HandshakeTable,
    SelectionError,
    default_handshakes_path,
    load_handshakes,
)

from .conftest import RAW

ARC_TIMES_UTC = (
    "2014-03-07T19:41:02.906Z",
    "2014-03-07T20:41:04.904Z",
    "2014-03-07T21:41:26.905Z",
    "2014-03-07T22:41:21.906Z",
    "2014-03-08T00:10:59.928Z",
    "2014-03-08T00:19:29.416Z",
)
ARC_BTOS_US = (11500, 11740, 12780, 14540, 18040, 18400)


# --- helpers


def _raw() -> Path:
    if not RAW.is_dir():
        pytest.fail(f"reference data not found at {RAW}")
    return RAW


def _read_csv(path: Path) -> list[dict[str, str]]:
    with path.open(newline="", encoding="utf-8") as f:
        return list(csv.DictReader(line for line in f if not line.startswith("#")))


def _log_time_s(row: dict[str, str]) -> float:
    """Seconds after the epoch of a log row (its date and its ms-precision clock time)."""
    return parse_utc(f"{row['date']}T{row['time_utc']}Z")


@pytest.fixture(scope="module")
def table() -> HandshakeTable:
    return load_handshakes()


@pytest.fixture(scope="module")
def su_log() -> list[dict[str, str]]:
    return _read_csv(_raw() / "inmarsat-su-log-2014" / "su_log_2014.csv")


@pytest.fixture(scope="module")
def r_log() -> list[dict[str, str]]:
    return _read_csv(_raw() / "inmarsat-su-log-2014" / "r_channel_rx_2014.csv")


@pytest.fixture(scope="module")
def table6() -> list[dict[str, str]]:
    return _read_csv(_raw() / "ashton-2015-jnav" / "table6_refined_measurements.csv")


def _data_lines(path: Path) -> list[str]:
    return path.read_text(encoding="utf-8").splitlines()


def _line_of(lines: list[str], name: str) -> int:
    """1-based line number of the data row called ``name``."""
    return next(i for i, s in enumerate(lines, start=1) if s.startswith(name + ","))


# --- the typed-in values against the log


def test_every_r_channel_burst_from_1825_is_in_the_table(table: HandshakeTable, r_log) -> None:
    t0, t1 = parse_utc("18:25:27.421"), parse_utc("00:19:37.443")
    log_rows = [r for r in r_log if r["channel_type"] == "R-Channel RX" and t0 <= _log_time_s(r) <= t1]
    assert len(log_rows) == 14
    by_time = {h.time_utc: h for h in table if h.channel != "C"}
    assert len(by_time) == 14  # and the table has no other R-channel rows
    for r in log_rows:
        iso = format_utc(_log_time_s(r))
        assert iso in by_time, f"log burst {iso} missing from the table"
        h = by_time[iso]
        assert h.channel_name == r["channel_name"], iso
        assert h.channel_unit == int(r["channel_unit_id"]), iso
        assert h.message == r["su_type"], iso
        assert h.bto_raw_us == float(r["bto_us"]), iso
        assert h.bfo_hz == float(r["bfo_hz"]), iso
        assert h.channel == ("R600" if "-R600-" in r["channel_name"] else "R1200"), iso
        assert h.n_bursts == 1


def test_voice_call_means_match_the_c_channel_bursts(table: HandshakeTable, su_log) -> None:
    c_rx = [r for r in su_log if r["channel_type"] == "C-Channel RX" and r["bfo_hz"]]
    # each call: every C-channel RX burst from the first Call Progress to the last Channel Release
    windows = {
        "call1839": ("18:39:55.354", "18:40:56.354", 51, 86, 90),
        "call2314": ("23:14:00.904", "23:15:02.032", 29, 216, 222),
    }
    counted = 0
    for name, (start, end, n, lo, hi) in windows.items():
        t0, t1 = parse_utc(start), parse_utc(end)
        bursts = [r for r in c_rx if t0 <= _log_time_s(r) <= t1]
        bfos = [int(r["bfo_hz"]) for r in bursts]
        assert len({(r["time_utc"], r["channel_name"]) for r in bursts}) == len(bursts)  # no repeats
        assert len(bfos) == n and min(bfos) == lo and max(bfos) == hi
        h = table.by_name(name)
        assert h.channel == "C" and h.n_bursts == n
        assert h.bfo_hz == round(sum(bfos) / len(bfos))
        assert t0 <= h.time_s <= t1
        assert h.bto_raw_us is None and h.bto_us is None and h.sigma_bto_us is None
        counted += len(bfos)
    assert counted == len(c_rx)  # the two calls are all the C-channel RX bursts of the log
    # the means from the log: 87.8 and 217.3 Hz, which round to [A15] Table 6's 88 and 217 Hz (notes 2-3)
    assert round(np.mean([int(r["bfo_hz"]) for r in c_rx if r["time_utc"] < "19"]), 2) == 87.82
    assert round(np.mean([int(r["bfo_hz"]) for r in c_rx if r["time_utc"] > "19"]), 2) == 217.28


def test_corrections_match_ashton_table6(table: HandshakeTable, table6) -> None:
    rows = [r for r in table6 if parse_utc(r["time_utc"]) >= parse_utc("18:25")]
    assert len(rows) == 9
    matched = []
    for r in rows:
        t = parse_utc(r["time_utc"])  # Table 6 prints whole seconds
        near = [h for h in table if abs(h.time_s - t) <= 0.6 and h.use_bfo]
        assert len(near) == 1, r["time_utc"]
        h = near[0]
        matched.append(h.name)
        assert h.bfo_hz == float(r["bfo_hz"]), r["time_utc"]
        assert h.channel_name == r["channel_name"], r["time_utc"]
        assert h.message == r["su_type"], r["time_utc"]
        if r["bto_us"]:
            assert h.bto_us == float(r["bto_us"]) and h.use_bto and h.defines_arc, r["time_utc"]
        else:
            assert h.bto_us is None, r["time_utc"]
        if r["note"] == "1":
            assert h.channel == "R600"
            assert h.bto_us == h.bto_raw_us - BTO_R600_OFFSET_US
    # our usable BFOs are exactly Ashton's refined set from 18:25 on, and so are the arc-defining BTOs
    assert tuple(matched) == table.select("bfo").names
    assert [h.name for h in table.arcs()] == [n for n, r in zip(matched, rows, strict=True) if r["bto_us"]]


def test_corrections_and_flags(table: HandshakeTable) -> None:
    for h in table:
        if h.channel == "R600":
            assert h.message.startswith("0x10 - Log-on Request")
            assert h.bto_us == h.bto_raw_us - BTO_R600_OFFSET_US
            assert h.sigma_bto_us == 62
            assert "4600" in h.bto_correction
        elif h.channel == "R1200" and h.bto_us is not None:
            assert h.sigma_bto_us == (43 if h.name == "0019b" else 29)  # DSTG: 43 us on the corrected anomalous burst
        assert h.sigma_bfo_hz == 7
        assert (h.arc is not None) == h.use_bto
        assert (h.sigma_bto_us is None) == (h.bto_us is None)
    late = table.by_name("0019b")
    assert late.bto_raw_us == 49660 and late.bto_us == 49660 - 4 * 7820 == 18380
    assert not late.use_bto and not late.use_bfo and late.bfo_hz == -2
    early = table.by_name("1825b")
    assert early.bto_raw_us == 51700 and early.bto_us is None and early.bfo_hz == 273
    assert not early.use_bto and not early.use_bfo and early.arc is None
    first = table.by_name("1825a")
    assert first.use_bfo and first.bfo_hz == 142 and first.bto_us == 12520
    # arc 1: every usable BTO of the 18:25-18:28 group, defined by the 18:25:27 log-on request
    assert [h.name for h in table if h.arc == 1] == ["1825a", "1827a", "1827b", "1827c", "1828a", "1828b"]
    assert table.arcs()[0] is first


def test_package_file_is_cited_and_packaged() -> None:
    path = default_handshakes_path()
    assert path.name == "handshakes.csv" and path.is_file()
    header = "\n".join(s for s in _data_lines(path) if s.startswith("#"))
    for needle in (
        "Department of Civil Aviation Malaysia",
        "27 May 2014",
        "Ashton",
        "J. Navigation 68",
        "Tables 1 and 6",
        "CC BY 3.0",
        "DSTG",
        "4600",
        "7820",
    ):
        assert needle in header, needle


# --- the table object


def test_table_basics(table: HandshakeTable) -> None:
    assert len(table) == 16
    assert isinstance(table[0], Handshake) and table[0].name == "1825a"
    assert table[-1].name == "0019b"
    assert isinstance(table[1:3], HandshakeTable) and len(table[1:3]) == 2
    assert [h.name for h in table] == list(table.names)
    assert len(set(table.names)) == len(table)
    assert np.all(np.diff(table.times_s) > 0)
    assert table.times_s[0] == pytest.approx(18 * 3600 + 25 * 60 + 27.421)
    assert table.by_name("arc7").time_s == pytest.approx(86400 + 19 * 60 + 29.416)
    for h in table:
        assert h.time_s == pytest.approx(parse_utc(h.time_utc))
        assert h.time_utc.endswith("Z") and len(h.time_utc) == 24
    bto = table.bto_us
    assert np.isnan(bto[table.names.index("call1839")]) and bto[0] == 12520
    assert table.bfo_hz.shape == (16,) and table.bfo_hz.dtype == float
    with pytest.raises(ValueError):
        table.bto_us[0] = 1.0  # read-only
    with pytest.raises(dataclasses.FrozenInstanceError):
        table[0].bfo_hz = 0.0  # type: ignore[misc]
    with pytest.raises(KeyError, match="arc9"):
        table.by_name("arc9")
    text = str(table)
    assert "arc7" in text and "18:25:27.421" in text and "18400" in text
    assert repr(table).startswith("<HandshakeTable: 16 records")
    assert load_handshakes() == table and hash(load_handshakes()) == hash(table)


# --- selections


@pytest.mark.parametrize(
    "spec",
    [
        "arcs 2-7",
        "arcs 2\u20137",
        "Arcs 2 \u2014 7",
        "arcs 2 to 7",
        "arcs 2,3,4,5,6,7",
        "pleter2016",
        "optimal-search",
        "optimal search",
        "the six arcs of the optimal-search paper",
        "  The six arcs of the Optimal-Search paper ",
        "arc2,arc3,arc4,arc5,arc6,arc7",
    ],
)
def test_select_the_six_arcs(table: HandshakeTable, spec: str) -> None:
    six = table.select(spec)
    assert len(six) == 6
    assert [h.time_utc for h in six] == list(ARC_TIMES_UTC)
    assert tuple(six.bto_us) == ARC_BTOS_US
    assert [h.arc for h in six] == [2, 3, 4, 5, 6, 7]
    assert six == load_handshakes().select("arcs 2-7")


def test_select_other_forms(table: HandshakeTable) -> None:
    assert table.select("all") == table
    assert table.select("arc 7").names == ("arc7",)
    assert table.select("arc7").names == ("arc7",)
    assert table.select("arc 1").names == ("1825a",)
    assert table.select("arcs 2,3,7").names == ("arc2", "arc3", "arc7")
    assert table.arcs().names == ("1825a", "arc2", "arc3", "arc4", "arc5", "arc6", "arc7")
    bto = table.select("bto")
    assert len(bto) == 12 and all(h.use_bto for h in bto) and not np.any(np.isnan(bto.bto_us))
    bfo = table.select("bfo")
    assert {"call1839", "call2314"} <= set(bfo.names) and all(h.use_bfo for h in bfo)
    expected = ("arc2", "arc3", "arc4", "arc5", "call2314", "arc6")
    assert table.select("bfo-only").names == expected
    assert table.select("tas2015").names == expected
    assert table.select("BFO only").names == expected
    group = table.select("18:25-18:29")
    assert group.names == ("1825a", "1825b", "1827a", "1827b", "1827c", "1828a", "1828b")
    assert table.select("18:25\u201318:29") == group
    assert table.select("23:00-00:30").names == ("call2314", "arc6", "arc7", "0019b")
    assert table.select("00:19:30-00:19:40").names == ("0019b",)
    assert table.select("arc5, 1825a").names == ("1825a", "arc5")  # time order


@pytest.mark.parametrize(
    "spec",
    [
        "",
        "arcs",
        "arcs 9",
        "arcs 0-3",
        "arcs 7-2",
        "arcs 2;3",
        "nonsense",
        "arc2,nope",
        "18:30-18:25",
        "12:00-12:30",
        "25:00-26:00",
        "bfo-only please",
    ],
)
def test_bad_selections_raise(table: HandshakeTable, spec: str) -> None:
    with pytest.raises(SelectionError) as info:
        table.select(spec)
    assert isinstance(info.value, ValueError) and isinstance(info.value, Mh370Error)
    assert "\n" not in str(info.value)


def test_selection_error_lists_valid_forms(table: HandshakeTable) -> None:
    with pytest.raises(ValueError, match="valid forms: 'all', 'arc 7', 'arcs 2-7'"):
        table.select("the seven arcs")


# --- loader errors


def _assert_one_line(err: DataFileError, path: Path, *fragments: str) -> None:
    msg = str(err)
    assert "\n" not in msg
    assert msg.startswith(str(path) + ": ")
    for frag in fragments:
        assert frag in msg, (frag, msg)


def test_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "nope.csv"
    with pytest.raises(DataFileError) as info:
        load_handshakes(path)
    _assert_one_line(info.value, path, "no such file")


def _edited_copy(tmp_path: Path, name: str, column: str, value: str) -> tuple[Path, int]:
    """Copy of the packaged table with one cell changed; returns the path and that row's line number."""
    lines = _data_lines(default_handshakes_path())
    header = next(s for s in lines if not s.startswith("#")).split(",")
    n = _line_of(lines, name)
    cells = next(csv.reader([lines[n - 1]]))
    cells[header.index(column)] = value
    lines[n - 1] = ",".join(f'"{c}"' if "," in c else c for c in cells)
    path = tmp_path / "handshakes.csv"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path, n


def test_edited_copy_roundtrips(tmp_path: Path, table: HandshakeTable) -> None:
    path, _ = _edited_copy(tmp_path, "arc3", "bfo_hz", "141")
    assert load_handshakes(path) == table


@pytest.mark.parametrize(
    ("name", "column", "value", "fault"),
    [
        ("arc3", "bfo_hz", "14x", "not a number: '14x'"),
        ("arc3", "bto_us", "11,740", "expected 18 fields"),
        ("arc4", "time_utc", "21:61:26", "not a clock time"),
        ("arc5", "channel", "R2400", "'R2400' is not one of"),
        ("arc6", "use_bto", "maybe", "not true/false"),
        ("arc6", "n_bursts", "0", "0 is below 1"),
        ("arc2", "sigma_bto_us", "", "must be given exactly where bto_us is given"),
        ("call2314", "bto_us", "12000", "the C channel has no BTO"),
        ("arc3", "name", "arc2", "duplicate name 'arc2' (first on line"),
        ("arc3", "arc", "2", "arc 2 is already defined on line"),
    ],
)
def test_malformed_rows(tmp_path: Path, name: str, column: str, value: str, fault: str) -> None:
    path, line = _edited_copy(tmp_path, name, column, value)
    if column == "bto_us" and "," in value:  # write the comma unquoted: a row with one field too many
        text = path.read_text(encoding="utf-8").replace('"11,740"', "11,740")
        path.write_text(text, encoding="utf-8")
    with pytest.raises(DataFileError) as info:
        load_handshakes(path)
    expected = [f"line {line}: ", fault]
    if "fields" not in fault:
        expected.append(f"column {column if column != 'arc' else 'defines_arc'}: ")
    _assert_one_line(info.value, path, *expected)


def test_missing_column_and_empty_file(tmp_path: Path) -> None:
    lines = _data_lines(default_handshakes_path())
    n = next(i for i, s in enumerate(lines, start=1) if not s.startswith("#"))
    lines[n - 1] = lines[n - 1].replace(",sigma_bfo_hz,", ",sigma_bfo,")
    path = tmp_path / "h.csv"
    path.write_text("\n".join(lines), encoding="utf-8")
    with pytest.raises(DataFileError) as info:
        load_handshakes(path)
    _assert_one_line(info.value, path, f"line {n}: header: missing column(s) sigma_bfo_hz")
    empty = tmp_path / "empty.csv"
    empty.write_text("# only a comment\n", encoding="utf-8")
    with pytest.raises(DataFileError, match="no header line"):
        load_handshakes(empty)


# --- the row model: plausible ranges, what else is refused, what is accepted

RANGE_FAULTS = [
    ("arc3", "bto_us", "-100", "-100 is outside [0, 50000]"),  # ended as epsilon 32 752 km before
    ("arc3", "bto_us", "1e300", "1e+300 is outside [0, 50000]"),  # ended as an IPOPT failure
    ("arc3", "bto_raw_us", "-1", "-1 is outside [0, 100000]"),
    ("arc3", "bfo_hz", "1e6", "1e+06 is outside [-5000, 5000]"),
    ("arc3", "sigma_bto_us", "1e-300", "1e-300 is outside [1, 10000]"),  # ended as an IPOPT failure
    ("arc3", "sigma_bto_us", "0", "0 is outside [1, 10000]"),
    ("arc3", "sigma_bfo_hz", "-7", "-7 is outside [0.1, 1000]"),
    ("arc3", "sigma_bfo_hz", "5e5", "500000 is outside [0.1, 1000]"),
    ("arc3", "bfo_hz", "nan", "not a finite number: 'nan'"),
    ("arc3", "channel_unit", "-1", "-1 is below 0"),
]


@pytest.mark.parametrize(
    ("name", "column", "value", "fault"), RANGE_FAULTS, ids=[f"{r[1]}={r[2]}" for r in RANGE_FAULTS]
)
def test_values_outside_their_plausible_range(tmp_path: Path, name: str, column: str, value: str, fault: str) -> None:
    path, line = _edited_copy(tmp_path, name, column, value)
    with pytest.raises(DataFileError) as info:
        load_handshakes(path)
    _assert_one_line(info.value, path, f"line {line}: column {column}: ", fault)


def test_the_bto_range_holds_every_aircraft_the_satellite_sees() -> None:
    """[0, 50 000] us is wider than the BTOs of the BTO model for an aircraft anywhere in view, sea level to
    50 000 ft, over the ephemeris's span (independent of the table: the model's geometry)."""
    from mh370nlp.inputs.handshake_row import RANGES
    from mh370nlp.models.bto import bto_us_geodetic
    from mh370nlp.models.geodesy import geodetic_to_ecef
    from mh370nlp.models.satellite import ephemeris

    eph = ephemeris("table4")
    lat, lon = (a.ravel() for a in np.meshgrid(np.arange(-90.0, 90.5, 2.0), np.arange(-180.0, 180.0, 2.0)))
    lo, hi = np.inf, -np.inf
    for t in np.linspace(eph.t_min_s, eph.t_max_s, 5):
        sat = np.asarray(eph.position(t)).reshape(3)
        for h in (0.0, 15240.0):
            p = np.stack(geodetic_to_ecef(lat, lon, h), axis=-1)
            seen = np.einsum("ij,ij->i", sat - p, p) >= 0.0  # the satellite above the horizon
            b = bto_us_geodetic(t, lat[seen], lon[seen], h)
            lo, hi = min(lo, b.min()), max(hi, b.max())
    limits, _ = RANGES["bto_us"]
    assert limits["ge"] < lo < 5000.0 and 40000.0 < hi < limits["le"]


def test_every_shipped_value_is_inside_its_range(table: HandshakeTable) -> None:
    from mh370nlp.inputs.handshake_row import RANGES

    for column, (limits, _) in RANGES.items():
        values = getattr(table, column)
        values = values[np.isfinite(values)]
        assert values.size and (values >= limits["ge"]).all() and (values <= limits["le"]).all(), column


def test_a_byte_order_mark_is_accepted(tmp_path: Path, table: HandshakeTable) -> None:
    """(a spreadsheet's UTF-8 CSV begins with one; it was read as part of the first column's name)"""
    path = tmp_path / "bom.csv"
    path.write_bytes(b"\xef\xbb\xbf" + default_handshakes_path().read_bytes())
    assert load_handshakes(path) == table
    noncomment = tmp_path / "bom-header.csv"
    lines = [s for s in _data_lines(default_handshakes_path()) if not s.startswith("#")]
    noncomment.write_bytes(b"\xef\xbb\xbf" + "\n".join(lines).encode())  # the mark right before the header
    assert load_handshakes(noncomment) == table


def _returns_within(seconds: float, fn):
    """``fn()``'s exception or value, failing the test if it does not come back within ``seconds``."""
    import threading

    out: list = []

    def run():
        try:
            out.append(fn())
        except Exception as exc:  # noqa: BLE001 - handed back to the test
            out.append(exc)

    t = threading.Thread(target=run, daemon=True)
    t.start()
    t.join(seconds)
    assert out, f"no answer within {seconds} s (a hang)"
    return out[0]


def test_a_fifo_or_a_device_is_refused_at_once(tmp_path: Path) -> None:
    import os

    fifo = tmp_path / "fifo.csv"
    os.mkfifo(fifo)
    err = _returns_within(10.0, lambda: load_handshakes(fifo))
    assert isinstance(err, DataFileError) and str(err) == f"{fifo}: is a FIFO (a named pipe), not a regular file"
    err = _returns_within(10.0, lambda: load_handshakes("/dev/zero"))
    assert isinstance(err, DataFileError) and str(err) == "/dev/zero: is a device, not a regular file"


def test_not_utf8_is_one_line(tmp_path: Path) -> None:
    path = tmp_path / "latin1.csv"
    path.write_bytes(default_handshakes_path().read_bytes().replace(b"Ashton", "\xc5shton".encode("latin-1")))
    with pytest.raises(DataFileError) as info:
        load_handshakes(path)
    _assert_one_line(info.value, path, "not UTF-8 text")


def test_the_row_model_parses_cells_and_names_the_column() -> None:
    from pydantic import ValidationError

    from mh370nlp.inputs.handshake_row import HandshakeRow

    lines = [s for s in _data_lines(default_handshakes_path()) if not s.startswith("#")]
    header = lines[0].split(",")
    cells = dict(zip(header, next(csv.reader([lines[9]])), strict=True))  # arc2
    h = HandshakeRow.model_validate(cells).handshake
    assert (h.name, h.time_utc, h.bto_us, h.arc, h.use_bfo) == ("arc2", "2014-03-07T19:41:02.906Z", 11500.0, 2, True)
    with pytest.raises(ValidationError) as info:
        HandshakeRow.model_validate({**cells, "use_bto": "false"})
    err = info.value.errors()[0]
    assert err["ctx"]["key"] == "arc" and "exactly where use_bto is true" in err["ctx"]["fault"]
