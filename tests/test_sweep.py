"""The multistart sweep: grid, clusters, summary and tables, resume, Dask, worker crashes, timeouts, Ctrl-C."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
import types
from dataclasses import replace

import pytest

from mh370nlp.core.errors import Mh370Error
from mh370nlp.inputs.problem import Axis, load_problem
from mh370nlp.results.documents import schema, validate
from mh370nlp.search import sweep, tables

from .conftest import ROOT, WEATHER_NC

PLETER = ROOT / "problems" / "pleter2016.toml"
TINY_BOX = {
    "ttt_min": Axis(12.5, 13.5, 1.0),
    "tk_deg": Axis(186.0, 188.0, 2.0),
    "speed": Axis(0.835, 0.835, 0.01),
    "fl": Axis(390.0, 390.0, 10.0),
}
TINY_TOML_SWEEP = """
[sweep]
threshold_km = 25.0
timeout_s = 300.0
retries = 1
boxes = ["tiny"]
bounds = {{ tk_deg = {{ lower = 111.0, upper = 471.0 }} }}

[sweep.starts.tiny]
ttt_min = {{ lower = 12.5, upper = {ttt_hi}, step = {ttt_step} }}
tk_deg = {{ lower = 186.0, upper = 188.0, step = {tk_step} }}
mach = {{ lower = 0.835, upper = 0.835, step = 0.01 }}
fl = {{ lower = 390.0, upper = 390.0, step = 10.0 }}
"""


def tiny_problem(**sweep_changes):
    """pleter2016 with fuel off and a 2x2x1x1 start box around TTT 13, TK 187, M 0.835, FL 390."""
    p = load_problem(PLETER)
    return replace(
        p, fuel_constraint="off", sweep=replace(p.sweep, starts={"tiny": TINY_BOX}, boxes=("tiny",), **sweep_changes)
    )


def tiny_toml(folder, ttt_hi=13.5, ttt_step=1.0, tk_step=2.0):
    """The same problem as a file (for the command line)."""
    text = PLETER.read_text().split("# mh370nlp sweep:")[0]
    text = text.replace('constraint = "soft"', 'constraint = "off"')
    text = text.replace('path = "../data/weather/gdas1_20140307T18_20140308T03.nc"', f'path = "{WEATHER_NC}"')
    path = folder / "tiny.toml"
    path.write_text(text + TINY_TOML_SWEEP.format(ttt_hi=ttt_hi, ttt_step=ttt_step, tk_step=tk_step))
    return path


def lines(path):
    return [json.loads(ln) for ln in path.read_text().splitlines() if ln.strip()]


def same_clusters(a, b):
    assert len(a) == len(b)
    for ca, cb in zip(a, b, strict=True):
        for k in ("ttt_min", "tk_unwrapped_deg", "mach", "fl"):
            assert ca["parameters"][k] == pytest.approx(cb["parameters"][k], abs=1e-6), k
        assert ca["epsilon_km"] == pytest.approx(cb["epsilon_km"], abs=1e-6)
        assert ca["count"] == cb["count"]


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "tiny"
    t0 = time.perf_counter()
    result = sweep.run_sweep(tiny_problem(), out, weather=WEATHER_NC, jobs=1, quiet=True)
    result.elapsed_s = time.perf_counter() - t0
    return result


# ------------------------------------------------------------------------------------ the grid
def test_start_grid_ids_bounds_and_fl_groups():
    p = load_problem(PLETER)
    starts = sweep.start_grid(p)
    assert len(starts) == 3 * 3 * 3 * 4 + 2 * 11 * 2 * 2  # refined + discovery
    assert len({s.id for s in starts}) == len(starts)
    fls = [s.params["fl"] for s in starts]
    assert fls == sorted(fls)  # grouped by flight level
    assert [s.id for s in sweep.start_grid(p)] == [s.id for s in starts]  # stable
    assert {s.box for s in sweep.start_grid(p, ["discovery"])} == {"discovery"}
    eff = sweep.sweep_problem(p)
    assert (eff.bounds["tk_deg"].lower, eff.bounds["tk_deg"].upper) == (111.0, 471.0)
    assert not eff.bounds["fl"].free and eff.bounds["ttt_min"] == p.bounds["ttt_min"]
    assert sweep.start_id("a", starts[0].params) != sweep.start_id("b", starts[0].params)
    with pytest.raises(Mh370Error, match="no start box"):
        sweep.start_grid(p, ["nope"])
    bad = replace(p, sweep=replace(p.sweep, starts={"x": {"tk_deg": Axis(100.0, 110.0, 10.0)}}, boxes=("x",)))
    with pytest.raises(Mh370Error, match=r"sweep.starts.x.tk_deg: 100 outside the sweep bounds"):
        sweep.start_grid(bad)


# ------------------------------------------------------------------------- the tiny sweep, -j 1
@pytest.mark.slow
def test_tiny_sweep_summary_is_valid(tiny_run):
    out = tiny_run.out_dir
    doc = json.loads((out / "summary.json").read_text())
    validate(doc)
    import jsonschema

    jsonschema.Draft202012Validator.check_schema(schema("mh370nlp.sweep"))

    assert doc["kind"] == "mh370nlp.sweep" and doc["method"] == "nlp" and doc["schema_version"] == "1.0"
    c = doc["counts"]
    assert (c["starts"], c["done"], c["failed"]) == (4, 4, 0)
    assert c["clusters"] == len(doc["clusters"]) == len(doc["solutions"]) >= 1
    assert c["consistent"] >= 1 and doc["threshold_km"] == 25.0
    assert sum(cl["count"] for cl in doc["clusters"]) == 4
    best = doc["clusters"][0]
    assert 13.0 < best["parameters"]["ttt_min"] < 14.0 and 186.0 < best["parameters"]["tk_deg"] < 189.0
    eps = [s["epsilon_km"] for s in doc["solutions"]]
    assert eps == sorted(eps)
    for s in doc["solutions"]:
        validate(s)  # each one exactly a solution document
        assert s["kind"] == "mh370nlp.solution" and s["fuel"]["constraint"] == "off"
    assert doc["problem"]["sha256"] == load_problem(PLETER).sha256
    assert doc["weather"]["file"] == WEATHER_NC.name and len(doc["weather"]["sha256"]) == 64
    spread = doc["endpoint_spread"]
    assert spread["lat_min_deg"] <= spread["lat_max_deg"] and spread["count"] == c["consistent"]
    runs = lines(out / "runs.jsonl")
    assert len(runs) == 4 and {r["status"] for r in runs} == {"ok"}
    for r in runs:
        assert set(r) >= {
            "id",
            "box",
            "start",
            "status",
            "success",
            "epsilon_km",
            "optimum",
            "iterations",
            "wall_time_s",
            "worker",
            "error",
        }
        assert r["start"]["mach"] == 0.835 and r["iterations"] > 0
    assert len(lines(out / "solutions.jsonl")) == 4
    with pytest.raises(Exception, match="is not valid|required"):
        bad = dict(doc)
        bad.pop("counts")
        validate(bad)


@pytest.mark.slow
def test_tiny_sweep_tables(tiny_run):
    out = tiny_run.out_dir
    import csv

    rows = list(csv.DictReader((out / "consistent.csv").open()))
    head = ["epsilon_km", "ttt_min", "tk_deg", "mach", "fl"]
    cols = list(rows[0])
    assert cols[:5] == head
    for arc in range(2, 8):
        for q in ("lat_deg", "lon_deg", "gs_kt"):
            assert f"arc{arc}_{q}" in cols
    tail = ["end_lat_deg", "end_lon_deg", "fuel_error_pct", "fuel_error_s", "epsilon_no_wind_km"]
    assert cols[-8:] == [*tail, "bto_rms_us", "bfo_rms_hz", "bfo_bias_hz"]
    assert len(rows) == tiny_run.counts["consistent"]
    assert float(rows[0]["epsilon_km"]) == pytest.approx(tiny_run.solutions[0]["epsilon_km"], rel=1e-12)
    md = (out / "consistent.md").read_text().splitlines()
    assert md[0].startswith("| epsilon_km") and md[1].startswith("|---") and len(md) == 2 + len(rows)
    fl = list(csv.DictReader((out / "flight_levels.csv").open()))
    assert list(fl[0]) == ["fl", "consistent", "mean_epsilon_km", "min_epsilon_km", "solutions"]
    assert float(fl[0]["fl"]) == 390.0 and int(fl[0]["consistent"]) == len(rows)
    assert (out / "flight_levels.md").read_text().startswith("| fl")
    report = tiny_run.report()
    for needle in ("starts 4", "best solutions", "flight levels", "end points E", "latitude"):
        assert needle in report


@pytest.mark.slow
def test_tiny_sweep_geojson(tiny_run):
    gj = json.loads((tiny_run.out_dir / "endpoints.geojson").read_text())
    check_geojson(gj, n_points=tiny_run.counts["consistent"])


def check_geojson(gj, n_points):
    import shapely.geometry as sg

    assert gj["type"] == "FeatureCollection"
    poly = [f for f in gj["features"] if f["geometry"]["type"] == "Polygon"]
    pts = [f for f in gj["features"] if f["geometry"]["type"] == "Point"]
    assert len(poly) == 1 and len(pts) == n_points
    ring = poly[0]["geometry"]["coordinates"][0]
    assert len(poly[0]["geometry"]["coordinates"]) == 1 and len(ring) >= 4 and ring[0] == ring[-1]
    assert all(len(c) == 2 and -180 <= c[0] <= 180 and -90 <= c[1] <= 90 for c in ring)
    shape = sg.shape(poly[0]["geometry"])
    assert shape.is_valid and shape.exterior.is_ccw  # RFC 7946: counter-clockwise exterior
    for f in pts:
        lon, lat = f["geometry"]["coordinates"]
        assert shape.contains(sg.Point(lon, lat))
        assert tables.point_in_ring(lon, lat, ring)
        assert "epsilon_km" in f["properties"]
    props = poly[0]["properties"]
    lats = [f["geometry"]["coordinates"][1] for f in pts]
    assert props["lat_min_deg"] == pytest.approx(min(lats)) and props["lat_max_deg"] == pytest.approx(max(lats))
    return shape


@pytest.mark.slow
def test_geojson_encloses_spread_end_points(tiny_run):
    """Many end points on both sides of the 7th arc, over 8 deg of latitude: all inside the polygon."""
    from mh370nlp.core.constants import T7_S
    from mh370nlp.models import bto, geodesy

    base = tiny_run.solutions[0]
    docs = []
    for i, (lat, off_km) in enumerate([(-30.0, 40.0), (-32.5, -60.0), (-34.0, 0.0), (-36.0, 85.0), (-38.0, -10.0)]):
        lon = bto.arc_longitudes(T7_S, 18400.0, lat, 0.0)[-1]
        az, _, _ = geodesy.geodesic_inverse(lat, lon, lat + 0.1, bto.arc_longitudes(T7_S, 18400.0, lat + 0.1, 0.0)[-1])
        la, lo, _ = geodesy.geodesic_direct(lat, lon, az + 90.0, 1000.0 * off_km)
        d = json.loads(json.dumps(base))
        d["end_point"]["lat_deg"], d["end_point"]["lon_deg"] = la, lo
        d["epsilon_km"] = 5.0 + i
        d["parameters"]["fl"] = 350.0 + 10 * (i % 2)
        docs.append(d)
    docs.append({**json.loads(json.dumps(base)), "epsilon_km": 99.0})  # not consistent: not in the map
    shape = check_geojson(tables.endpoints_geojson(docs, 25.0), n_points=5)
    assert shape.bounds[1] < -38.0 and shape.bounds[3] > -30.0
    _, rows = tables.flight_level_rows(docs, 25.0)
    assert [(r["fl"], r["consistent"], r["solutions"]) for r in rows] == [(350.0, 3, 3), (360.0, 2, 2), (390.0, 0, 1)]
    assert rows[2]["mean_epsilon_km"] is None
    assert rows[0]["mean_epsilon_km"] == pytest.approx((5 + 7 + 9) / 3)
    assert tables.endpoints_geojson([], 25.0) == {"type": "FeatureCollection", "features": []}


# ------------------------------------------------------------------------------------- resume
@pytest.mark.slow
def test_resume_runs_only_missing_starts(tiny_run, tmp_path, monkeypatch):
    out = tmp_path / "resume"
    shutil.copytree(tiny_run.out_dir, out)
    runs = (out / "runs.jsonl").read_text().splitlines(keepends=True)
    dropped = [json.loads(runs[1])["id"], json.loads(runs[3])["id"]]
    # drop two lines, and leave a truncated last line (a crash while appending)
    (out / "runs.jsonl").write_text(runs[0] + runs[2] + runs[1][:40])
    calls = []
    real = sweep.run_start
    monkeypatch.setattr(sweep, "run_start", lambda task: calls.append(task["start"]["id"]) or real(task))
    again = sweep.run_sweep(tiny_problem(), out, weather=WEATHER_NC, jobs=1, quiet=True, progress=True)
    assert sorted(calls) == sorted(dropped)
    assert (again.ran, again.skipped) == (2, 2)
    recs = lines(out / "runs.jsonl")  # the truncated line is gone, every line parses
    assert sorted(r["id"] for r in recs) == sorted({r["id"] for r in recs})
    assert len(recs) == 4
    same_clusters(again.clusters, tiny_run.clusters)
    # nothing left to do: no solve, the summary is rebuilt from the files
    calls.clear()
    (out / "summary.json").unlink()
    third = sweep.run_sweep(tiny_problem(), out, weather=WEATHER_NC, jobs=1, quiet=True)
    assert calls == [] and third.ran == 0 and (out / "summary.json").exists()
    same_clusters(third.clusters, tiny_run.clusters)
    assert third.solutions[0]["epsilon_km"] == pytest.approx(tiny_run.solutions[0]["epsilon_km"], abs=1e-9)


@pytest.mark.slow
def test_another_setup_in_the_folder_is_refused(tiny_run, tmp_path):
    out = tmp_path / "other"
    shutil.copytree(tiny_run.out_dir, out)
    with pytest.raises(Mh370Error, match="another setup"):
        sweep.run_sweep(replace(tiny_problem(), objective="bto"), out, weather=WEATHER_NC, jobs=1, quiet=True)


# ----------------------------------------------------------------------------------------- Dask
@pytest.mark.slow
def test_dask_gives_the_same_solutions(tiny_run, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl:
        res = sweep.run_sweep(
            tiny_problem(), tmp_path / "dask", weather=WEATHER_NC, dask=cl.scheduler_address, quiet=True
        )
    assert res.backend.startswith("Dask")
    assert res.counts["done"] == 4 and res.counts["failed"] == 0
    assert len({r["worker"] for r in res.records}) == 2  # both workers took starts
    same_clusters(res.clusters, tiny_run.clusters)
    validate(json.loads((tmp_path / "dask" / "summary.json").read_text()))


# ------------------------------------------------------------------------- crashes and timeouts
@pytest.mark.slow
@pytest.mark.parametrize("times, expect", [(1, "ok"), (99, "worker-died")])
def test_worker_crash_is_retried(tiny_run, tmp_path, monkeypatch, times, expect):
    """A worker process that dies (os._exit) on a start: the start is retried in a fresh pool; one that dies
    every time is marked worker-died after sweep.retries; every other start completes."""
    victim = sweep.start_grid(tiny_problem())[0].id
    monkeypatch.setenv(sweep.CRASH_ENV, victim)
    monkeypatch.setenv(sweep.HOOK_TIMES_ENV, str(times))
    out = tmp_path / "crash"
    res = sweep.run_sweep(tiny_problem(), out, weather=WEATHER_NC, jobs=2, quiet=True)
    assert res.backend.startswith("2 spawn")
    marker = out / f".{sweep.CRASH_ENV.lower()}-{victim}"
    assert marker.exists()
    recs = {r["id"]: r for r in lines(out / "runs.jsonl")}
    assert len(recs) == 4 and len(lines(out / "runs.jsonl")) == 4
    assert recs[victim]["status"] == expect and recs[victim]["attempts"] >= 2
    assert all(r["status"] == "ok" for i, r in recs.items() if i != victim)
    if expect == "ok":
        assert len(marker.read_text().split()) == 1
        same_clusters(res.clusters, tiny_run.clusters)
    else:
        assert "worker process died" in recs[victim]["error"] and res.counts["failed"] == 1
        # charged 1 + retries times; one more when it died with another start in flight (then it is retried
        # alone, uncharged, so that the death is put down to the right start)
        assert len(marker.read_text().split()) in (2, 3)
        assert sum(c["count"] for c in res.clusters) == 3


@pytest.mark.slow
def test_timeout_marks_the_start_and_keeps_the_rest(tmp_path, monkeypatch):
    problem = tiny_problem(timeout_s=15.0, retries=0)
    victim = sweep.start_grid(problem)[1].id
    monkeypatch.setenv(sweep.SLEEP_ENV, victim)
    monkeypatch.setenv(sweep.SLEEP_S_ENV, "600")
    t0 = time.perf_counter()
    res = sweep.run_sweep(problem, tmp_path / "slow", weather=WEATHER_NC, jobs=2, quiet=True)
    assert time.perf_counter() - t0 < 120
    recs = {r["id"]: r for r in lines(tmp_path / "slow" / "runs.jsonl")}
    assert recs[victim]["status"] == "timeout" and "15 s" in recs[victim]["error"]
    assert all(r["status"] == "ok" for i, r in recs.items() if i != victim) and len(recs) == 4
    assert res.counts["failed"] == 1 and res.summary["status_counts"]["timeout"] == 1


# ------------------------------------------------------------------------------- command line
def _main(argv):
    from mh370nlp.cli.main import main

    return main(argv)


_SUBPROCESS = "import sys; from mh370nlp.cli.main import main; sys.exit(main(sys.argv[1:]))"


@pytest.mark.slow
def test_cli_report_and_errors(tiny_run, tmp_path, capsys, monkeypatch):
    toml = tiny_toml(tmp_path)
    out = tmp_path / "cli"
    assert _main(["sweep", str(toml), "-o", str(out), "-j", "1", "--weather", str(WEATHER_NC)]) == 0
    text = capsys.readouterr().out
    for needle in ("starts 4, done 4", "best solutions", "flight levels", "end points E", "wrote summary.json"):
        assert needle in text
    same_clusters(json.loads((out / "summary.json").read_text())["clusters"], tiny_run.clusters)
    capsys.readouterr()
    assert _main(["sweep", str(toml), "-o", str(out), "--box", "nope"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("mh370nlp: error:") and "nope" in err[0]
    monkeypatch.setitem(sys.modules, "mh370nlp.search.grid", None)  # not available: a clear one-line error
    assert _main(["sweep", str(toml), "-o", str(tmp_path / "g"), "--method", "grid"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "grid method" in err[0]


@pytest.mark.slow
def test_grid_method_writes_the_same_tables(tiny_run, tmp_path, monkeypatch):
    """--method grid: a stand-in gridsearch module returning the sweep's solutions gives the same tables."""
    from mh370nlp.results.solution import HandshakeFit, Solution

    def to_solution(doc):
        d = {k: v for k, v in doc.items() if k not in ("schema_version", "kind")}
        d["handshakes"] = [HandshakeFit(**h) for h in d["handshakes"]]
        return Solution(**d)

    seen = {}

    class GridResult:
        def __len__(self):
            return 42

        def solutions(self, problem, weather, threshold_km):
            seen["threshold_km"] = threshold_km
            return [to_solution(s) for s in tiny_run.solutions]

    def grid_search(problem, weather, box=None):
        seen["box"] = box
        return GridResult()

    monkeypatch.setitem(sys.modules, "mh370nlp.search.grid", types.SimpleNamespace(grid_search=grid_search))
    res = sweep.run_grid(tiny_problem(), tmp_path / "grid", weather=WEATHER_NC, threshold_km=25.0)
    assert seen == {"box": "refined", "threshold_km": 25.0}
    doc = json.loads((tmp_path / "grid" / "summary.json").read_text())
    validate(doc)
    assert doc["method"] == "grid" and res.counts["clusters"] == len(tiny_run.clusters)
    assert doc["counts"]["starts"] == 42 and doc["counts"]["consistent"] == tiny_run.counts["consistent"]
    for name in ("consistent.csv", "flight_levels.csv", "endpoints.geojson"):
        assert (tmp_path / "grid" / name).read_text() == (tiny_run.out_dir / name).read_text()


@pytest.mark.slow
def test_ctrl_c_stops_cleanly_and_resumes(tmp_path, capsys):
    toml = tiny_toml(tmp_path, ttt_hi=14.5, ttt_step=0.5, tk_step=1.0)  # 5 x 3 = 15 starts
    out = tmp_path / "intr"
    args = ["sweep", str(toml), "-o", str(out), "-j", "2", "--weather", str(WEATHER_NC)]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        [sys.executable, "-c", _SUBPROCESS, *args],
        cwd=ROOT,
        env=env,
        text=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    runs = out / "runs.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not (runs.exists() and runs.read_text().count("\n") >= 1):
        time.sleep(0.1)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert "resume with" in stderr and "Traceback" not in stderr and str(out) in stderr
    kept = lines(runs)
    assert 1 <= len(kept) < 15
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] and summary["counts"]["done"] == len(kept)
    # resume: only the rest runs
    assert _main([*args[:4], "-j", "1", "--weather", str(WEATHER_NC), "-q"]) == 0
    recs = lines(runs)
    ids = [r["id"] for r in recs]
    assert len(ids) == len(set(ids)) == 15
    assert ids[: len(kept)] == [r["id"] for r in kept]
    summary = json.loads((out / "summary.json").read_text())
    assert not summary["interrupted"] and summary["counts"]["done"] == 15


@pytest.mark.slow
def test_grid_method_with_the_real_grid_search(tmp_path):
    pytest.importorskip("mh370nlp.search.grid")
    box = {"ttt_min": Axis(13.0, 13.5, 0.5), "tk_deg": Axis(187.0, 188.0, 1.0), "mach": Axis(0.83, 0.84, 0.01),
           "fl": Axis(390.0, 390.0, 10.0)}  # fmt: skip
    problem = replace(tiny_problem(), search={"tiny": box})
    res = sweep.run_grid(problem, tmp_path / "grid", weather=WEATHER_NC, boxes=["tiny"])
    doc = json.loads((tmp_path / "grid" / "summary.json").read_text())
    validate(doc)
    assert doc["method"] == "grid" and doc["counts"]["starts"] == 8 and res.counts["consistent"] >= 1
    assert len(doc["solutions"]) == doc["counts"]["consistent"]
    assert all(s["epsilon_km"] <= 25.0 for s in doc["solutions"])
    check_geojson(json.loads((tmp_path / "grid" / "endpoints.geojson").read_text()), len(doc["solutions"]))
