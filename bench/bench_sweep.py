"""Benchmark: the default ``mh370nlp sweep`` (the pipeline) against the exhaustive method (``--method exhaustive``),
both as a user runs them, in the same run (issue 12).

Each repetition runs both commands (alternating which goes first) into fresh folders and measures the wall time
and the CPU time of the command (its own and its workers'); it then reads both summaries and reports:

- the time ratio pipeline / exhaustive (target <= 0.2) and the pipeline's time (target < 60 s);
- the best epsilon of each (the pipeline's optima and consistent points against the exhaustive method's points);
- the share of the exhaustive method's consistent points (epsilon <= threshold) that the pipeline's region holds
  (>= 95 %);
- the pipeline's stages: tasks, trajectories or solves, summed task time (CPU) per stage.

The figures are medians over the repetitions (the machine is shared: a single run is noisy).

    .venv/bin/python bench/bench_sweep.py [-j 2] [--repeat 3] [--problem problems/pleter2016.toml]
    .venv/bin/python bench/bench_sweep.py --pipeline-only [--repeat 3]   # the pipeline alone, with its stages
"""

from __future__ import annotations

import argparse
import json
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "mh370nlp"]


def run(args: list[str], out: Path) -> dict:
    """One command into ``out``: wall and CPU seconds (the command and its children), and its summary."""
    if out.exists():
        shutil.rmtree(out)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    done = subprocess.run([*CLI, *args, "-o", str(out), "-q"], capture_output=True, text=True, cwd=ROOT)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(args)}: exit {done.returncode}\n{done.stderr}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"wall_s": wall, "cpu_s": cpu, "summary": json.loads((out / "summary.json").read_text())}


def key(params: dict, speed: str) -> tuple:
    return tuple(round(float(params[k]), 6) for k in ("ttt_min", "tk_deg", speed, "fl"))


def compare(pipe: dict, grid: dict) -> dict:
    """Best epsilon and the coverage of the exhaustive method's consistent points by the pipeline's region."""
    thr = grid["threshold_km"]
    speed = "mach" if "mach" in (grid["solutions"] or [{}])[0].get("parameters", {"mach": 0}) else "tas_kt"
    gpts = {
        key({**s["parameters"], "tk_deg": s["parameters"]["tk_unwrapped_deg"]}, speed): s["epsilon_km"]
        for s in grid["solutions"]
        if s["epsilon_km"] <= thr
    }
    ppts = {key(p["parameters"], speed): p["epsilon_km"] for r in pipe["region"] for p in r["points"]}
    held = [k for k in gpts if k in ppts]
    eps_diff = max((abs(gpts[k] - ppts[k]) for k in held), default=0.0)
    best_pipe = min([s["epsilon_km"] for s in pipe["solutions"]] + list(ppts.values()))
    return {
        "exhaustive_consistent": len(gpts),
        "pipeline_consistent": len(ppts),
        "held": len(held),
        "coverage": len(held) / len(gpts) if gpts else 1.0,
        "max_eps_diff_km": eps_diff,
        "exhaustive_best_km": min(gpts.values()) if gpts else float("nan"),
        "pipeline_best_km": best_pipe,
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("-j", "--jobs", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--problem", default="problems/pleter2016.toml")
    ap.add_argument("--pipeline-only", action="store_true")
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench_sweep_"))
    rows = []
    for i in range(a.repeat):
        order = ["pipeline", "exhaustive"] if i % 2 == 0 else ["exhaustive", "pipeline"]
        if a.pipeline_only:
            order = ["pipeline"]
        res = {}
        for m in order:
            extra = ["--method", "exhaustive"] if m == "exhaustive" else []
            res[m] = run(["sweep", a.problem, "-j", str(a.jobs), *extra], tmp / f"{m}{i}")
        row = {f"{m}_{k}": v[k] for m, v in res.items() for k in ("wall_s", "cpu_s")}
        row["stages"] = res["pipeline"]["summary"]["stages"]
        if "exhaustive" in res:
            row.update(compare(res["pipeline"]["summary"], res["exhaustive"]["summary"]))
            row["ratio_wall"] = row["pipeline_wall_s"] / row["exhaustive_wall_s"]
            row["ratio_cpu"] = row["pipeline_cpu_s"] / row["exhaustive_cpu_s"]
        rows.append(row)
        print(json.dumps({k: (round(v, 3) if isinstance(v, float) else v) for k, v in row.items() if k != "stages"}))
    shutil.rmtree(tmp)
    med = {k: statistics.median(r[k] for r in rows) for k in rows[0] if isinstance(rows[0][k], (int, float))}
    print(f"\nmedians over {a.repeat} runs (-j {a.jobs}):")
    for k, v in med.items():
        print(f"  {k:22s} {v:10.3f}")
    stages = {}
    for r in rows:
        for s, v in r["stages"].items():
            if isinstance(v, dict):
                stages.setdefault(s, []).append(v)
    print("\npipeline stages (medians): tasks, points, summed task CPU s")
    for s, vs in stages.items():
        sm = {k: statistics.median(v[k] for v in vs) for k in ("tasks", "points", "cpu_time_s")}
        print(f"  {s:10s} {sm['tasks']:5.0f} {sm['points']:7.0f} {sm['cpu_time_s']:8.2f}")
    if not a.pipeline_only:
        ok = med["ratio_wall"] <= 0.2 and med["pipeline_wall_s"] < 60 and med["coverage"] >= 0.95
        ok &= med["pipeline_best_km"] <= med["exhaustive_best_km"] + 1e-6
        print(f"\ntargets (ratio <= 0.2, < 60 s, best eps no worse, coverage >= 95 %): {'met' if ok else 'NOT met'}")


if __name__ == "__main__":
    main()
