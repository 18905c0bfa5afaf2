"""Shared test fixtures: the project's own data (``data/``) and a few real results."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


DATA = ROOT / "data"
RAW = DATA / "raw"
WEATHER_NC = DATA / "weather" / "gdas1_20140307T18_20140308T03.nc"


@pytest.fixture(scope="session")
def raw_dir() -> Path:
    if not RAW.is_dir():
        pytest.fail(f"reference data not found at {RAW}")
    return RAW


@pytest.fixture(scope="session")
def weather_nc() -> Path:
    if not WEATHER_NC.is_file():
        pytest.fail(f"weather grid not found at {WEATHER_NC}")
    return WEATHER_NC


@pytest.fixture(scope="session")
def grid(weather_nc):
    """The shipped GDAS1 grid, opened once for the session (policy: raise)."""
    from mh370nlp.weather import open_weather

    return open_weather(weather_nc)


@pytest.fixture(scope="session")
def problem():
    """problems/pleter2016.toml with the fuel constraint off (the paper's validation setting)."""
    from dataclasses import replace

    from mh370nlp.inputs.problem import load_problem

    return replace(load_problem(ROOT / "problems" / "pleter2016.toml"), fuel_constraint="off")


def write_handshakes(path: Path, values: dict[str, dict[str, float]]) -> Path:
    """A copy of the shipped handshake table with some values replaced: ``{name: {column: value}}``
    (for twin experiments).  The citation header is kept."""
    import csv

    lines = (ROOT / "src" / "mh370nlp" / "data" / "handshakes.csv").read_text().splitlines()
    i0 = next(i for i, ln in enumerate(lines) if not ln.startswith("#"))
    rows = list(csv.DictReader(lines[i0:]))
    for r in rows:
        for col, v in values.get(r["name"], {}).items():
            r[col] = f"{v:.6f}"
    with path.open("w", newline="") as fh:
        fh.write("\n".join(lines[:i0]) + "\n")
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    return path


@pytest.fixture(scope="session")
def solution_doc(problem, grid):
    """A real solution document: pleter2016, FL 390, fuel off, from TTT 13 / TK 187 / M 0.835."""
    import json

    from mh370nlp.nlp.solver import Solver

    sol = Solver(problem, grid, fl_fixed=390.0).solve({"ttt_min": 13.0, "tk_deg": 187.0, "speed": 0.835, "fl": 390.0})
    assert sol.success
    return json.loads(sol.to_json())
