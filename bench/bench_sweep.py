"""Benchmark: the NLP sweep against the complete grid on the pleter2016 refined box, in the same run (issue 4).

Shows (1) the NLP sweep's best epsilon is no worse than the grid's best, (2) every family of the grid
(a connected group of points with epsilon <= 25 km) holds at least one NLP optimum, and (3) both wall times
and their ratio.  Both use the fuel constraint off (the paper's search; fuel is reported, not imposed).

    .venv/bin/python bench/bench_sweep.py [-j 2] [--out out/bench_sweep]
    .venv/bin/python bench/bench_sweep.py --quick [-j 2]   # the NLP sweep alone, 4 FLs, in-process and -j N
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from mh370nlp.inputs.problem import Axis, load_problem
from mh370nlp.search.grid import grid_search
from mh370nlp.search.multistart import run_sweep
from mh370nlp.weather import open_weather

ROOT = Path(__file__).resolve().parents[1]


# NLP starts: one per FL of the refined box (FL is a fixed parameter of each solve), at TTT 12 min, TK 188 deg,
# M 0.84.  (--start-mach 0.85 / --start-ttt 11 shows a slower start: 26 IPOPT iterations instead of 8.)
def bench_box(ttt: float, tk: float, mach: float, fl_top: float = 430.0) -> dict:
    return {
        "ttt_min": Axis(ttt, ttt, 1.0),
        "tk_deg": Axis(tk, tk, 1.0),
        "speed": Axis(mach, mach, 0.01),
        "fl": Axis(340.0, fl_top, 10.0),
    }


def time_sweep(problem, jobs: int) -> tuple[float, object]:
    out = Path(tempfile.mkdtemp(prefix="bench_sweep_"))
    t = time.perf_counter()
    sw = run_sweep(problem, out, jobs=jobs, boxes=["bench"], quiet=True, progress=False)
    dt = time.perf_counter() - t
    shutil.rmtree(out)
    return dt, sw


def quick(problem, jobs: int) -> None:
    """The sweep machinery's own cost: 4 starts (FL 340-370) in this process and on -j N worker processes."""
    for j in sorted({1, jobs}):
        dt, sw = time_sweep(problem, j)
        best = min(s["epsilon_km"] for s in sw.solutions)
        print(f"NLP sweep -j {j} ({sw.backend}): {sw.counts['starts']} starts, {dt:.1f} s wall, "
              f"{sw.counts['succeeded']} converged, best epsilon {best:.3f} km")  # fmt: skip


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("-j", "--jobs", type=int, default=2)
    ap.add_argument("--out", default=None, help="keep the sweep's output folder here")
    ap.add_argument("--start-ttt", type=float, default=12.0)
    ap.add_argument("--start-tk", type=float, default=188.0)
    ap.add_argument("--start-mach", type=float, default=0.84)
    ap.add_argument("--quick", action="store_true", help="the NLP sweep alone on 4 FLs (no grid)")
    a = ap.parse_args()
    problem = replace(load_problem(ROOT / "problems" / "pleter2016.toml"), fuel_constraint="off")
    box = bench_box(a.start_ttt, a.start_tk, a.start_mach, fl_top=370.0 if a.quick else 430.0)
    problem = replace(problem, sweep=replace(problem.sweep, starts={**problem.sweep.starts, "bench": box}))
    if a.quick:
        quick(problem, a.jobs)
        return
    weather = open_weather(problem.weather_path)

    t = time.perf_counter()
    grid = grid_search(problem, weather, box="refined", workers=a.jobs)
    t_grid = time.perf_counter() - t
    fams = grid.families(25.0)
    grid_best = float(np.nanmin(grid.epsilon_km))

    out = Path(a.out) if a.out else Path(tempfile.mkdtemp(prefix="bench_sweep_"))
    if out.exists():
        shutil.rmtree(out)
    t = time.perf_counter()
    sw = run_sweep(problem, out, jobs=a.jobs, boxes=["bench"], quiet=True, progress=False)
    t_nlp = time.perf_counter() - t
    sols = [s for s in sw.solutions if s.get("success", True)]
    nlp_best = min(s["epsilon_km"] for s in sols)
    opts = [
        {
            "ttt_min": s["parameters"]["ttt_min"],
            "tk_deg": s["parameters"]["tk_unwrapped_deg"],
            "speed": s["parameters"]["mach"],
            "fl": s["parameters"]["fl"],
            "eps": s["epsilon_km"],
        }  # fmt: skip
        for s in sols
    ]
    w_s, i_s = grid.meta.get("weather_s", 0), grid.meta.get("integration_s", 0)
    print(f"grid: {len(grid)} points, {t_grid:.1f} s wall (-j {a.jobs}); weather {w_s:.1f} s, integration {i_s:.1f} s")
    print(
        f"      best epsilon {grid_best:.3f} km; {int(grid.consistent(25.0).sum())} consistent points, "
        f"{len(fams)} families"
    )
    print(f"NLP:  {sw.counts['starts']} starts, {t_nlp:.1f} s wall (-j {a.jobs}), {len(sw.clusters)} distinct optima, "
          f"best epsilon {nlp_best:.3f} km")  # fmt: skip
    ok_best = nlp_best <= grid_best + 1e-6
    print(f"NLP best <= grid best: {ok_best} ({nlp_best:.3f} vs {grid_best:.3f} km)")
    # A grid family is a set of grid points; an NLP optimum is a point of the continuous parameter space.  The
    # family holds an optimum of the sweep when the local optimum of the family's basin -- IPOPT started from the
    # family's best grid point, at its FL -- is one of the sweep's optima (same cluster tolerances).  These check
    # solves are not part of the timed sweep.
    from mh370nlp.nlp.solver import Solver

    checker = Solver(problem, weather, fl_fixed=float(fams[0]["best"]["fl"]) if fams else 390.0)
    tol = problem.sweep.cluster_tol
    all_found = True
    for i, fam in enumerate(fams):
        b = fam["best"]
        basin = checker.solve({"ttt_min": b["ttt_min"], "tk_deg": b["tk_deg"], "speed": b["speed"], "fl": b["fl"]})
        bp = basin.parameters
        bv = {"ttt_min": bp["ttt_min"], "tk_deg": bp["tk_unwrapped_deg"], "speed": bp["mach"], "fl": bp["fl"]}
        hits = [o for o in opts if all(abs(o[k] - bv[k]) <= tol[k] for k in bv)]
        all_found &= bool(hits)
        print(f"family {i}: {fam['size']} points, best {fam['best_epsilon_km']:.3f} km at FL {b['fl']:.0f} "
              f"TK {b['tk_deg']:.0f}; basin optimum eps {basin.epsilon_km:.3f} km TK {bv['tk_deg']:.2f} "
              f"-> {'found by the sweep' if hits else 'NOT in the sweep'}")  # fmt: skip
    print(f"every family holds an NLP optimum: {all_found}")
    print(f"time ratio NLP / grid = {t_nlp / t_grid:.3f} (target <= 0.2)")


if __name__ == "__main__":
    main()
