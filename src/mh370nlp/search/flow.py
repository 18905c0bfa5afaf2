"""The state of one run of the pipeline, and the tasks each finished task leads to.

:class:`Flow` is the ``follow`` of the pipeline's one stage (:func:`mh370nlp.search.driver.run_stage`): it is
called with every result, this run's or a stored one, and returns the tasks that result makes possible.  Every
task's id is a hash of what it computes, so a resumed run derives the same tasks from the same results and
runs only those not finished.  The order of the stages, per region box:

    screen -> basins -> polish (each basin once) -> FL profile (each FL from its neighbour's optimum, moved on
           by the walk's last step; once more from the best grid point at that FL when IPOPT fails)
           -> region waves (to closure) -> verification (the NLP's integrator) -> density rounds (to convergence)

and the screen of each ``[sweep.screen]`` box leads to basins and polishes only.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..core.constants import speed_key_of
from ..inputs.problem import PARAMS, Problem
from . import density as dens
from . import region
from .basins import MERGED, POLISH, Basin, find_basins, merge_into_regions, start_objective
from .boxgrid import BoxGrid, split_cells
from .boxstate import BoxState, Cells, content_id
from .driver import Task
from .profile import STAGE_MU_ORACLE, walk
from .screen import FIELDS, join_parts
from .starts import start_id
from .status import SOLVER_FAILED

CHUNK_POINTS = 4096  # trajectories per evaluation task at most
SPLIT_POINTS = {"evaluate": 1500, "exact": 16}  # a batch is split among the workers when each gets this many
# the order in which waiting tasks run: the chain of solves first (it is the longest path), then the chain of
# evaluations (region waves -> verification -> density rounds), then the documents, which nothing waits on
PRIORITY = {
    "prepare": 0,
    "solve": 0,
    "screen": 1,
    "region": 2,
    "exact": 2,
    "density": 2,
    "document": 3,
}
MAX_DENSITY_ROUNDS = 4
EXACT_FIELDS = (
    "epsilon_km",
    "chi2",
    "lat7_deg",
    "lon7_deg",
    "end_lat_deg",
    "end_lon_deg",
    "fuel_t7_kg",
    "fuel_error_s",
    "left_grid",
)


class Flow:
    """The pipeline's dependencies (see the module doc).  ``base`` holds the arguments every task carries
    (problem or overrides, inputs, setup); ``problem`` is the problem as the sweep solves it."""

    def __init__(
        self,
        problem: Problem,
        base: dict,
        region_boxes: list[str],
        grids: dict[str, BoxGrid],
        spec: dict[str, dict],
        jobs: int,
    ):
        self.problem = problem
        self.sw = problem.sweep
        self.base = base
        self.region_boxes = list(region_boxes)
        self.grids = grids
        self.spec = spec
        self.jobs = max(1, int(jobs))
        self.boxes: dict[str, BoxState] = {}
        self.screens: dict[str, dict] = {}
        self.basins: list[Basin] = []
        self.polish_solves: dict[str, dict] = {}  # basin id -> the record of its solve
        self.polish: dict[str, dict] = {}  # basin id -> the record of its document
        self.profile_solves: dict[str, dict[float, dict]] = {b: {} for b in region_boxes}
        self.profile: dict[str, dict[float, dict]] = {b: {} for b in region_boxes}  # FL -> document (or solve)
        self.docs: dict[str, dict] = {}  # document record id -> solution document
        self.profile_basin: dict[str, Basin | None] = {}
        self.batches: dict[str, dict] = {}
        self.records: list[dict] = []
        self.awaiting: dict[str, set[str]] = {}  # region box -> basins whose polish is not in yet

    # ----------------------------------------------------------------------------------- the start
    def initial_tasks(self) -> list[Task]:
        tasks = []
        for box, g in self.grids.items():
            region_box = box in self.region_boxes
            strides = g.strides(self.sw.screen_steps) if region_box else {k: 1 for k in PARAMS}
            flat = g.subgrid(strides)
            if region_box:
                self.boxes[box] = BoxState(g, strides, flat)
            tasks += self._evaluate("screen", box, flat, g.points(flat))
        # one worker builds the NLP while another screens (with one worker, or in this process, no need)
        if self.jobs > 1 and self.base.get("problem") is None:
            start = self.problem.default_start()
            args = {**self.base, "kind": "prepare", "start": {"id": "prepare", "box": "", "params": start}}
            tasks.insert(
                0,
                Task(
                    id=content_id("prepare", self.base["setup"]),
                    args=args,
                    priority=PRIORITY["prepare"],
                    fields={"stage": "prepare"},
                ),
            )
        return tasks

    # ------------------------------------------------------------------------------------- the follow
    def __call__(self, record: dict, payload: Any) -> list[Task]:
        self.records.append(record)
        stage = record.get("stage")
        if stage in ("screen", "region", "exact", "density"):
            return self._batch_part(record, payload)
        if stage == "polish":
            return self._on_polish(record, payload)
        if stage == "profile":
            return self._on_profile(record, payload)
        if stage == "document":
            return self._on_document(record, payload)
        return []

    # ------------------------------------------------------------------------------------- batches
    def _evaluate(
        self,
        stage: str,
        box: str,
        flat,
        points: dict[str, np.ndarray],
        kind: str = "evaluate",
        meta: dict | None = None,
    ) -> list[Task]:
        """The tasks that evaluate ``points`` (grid points ``flat``, or children: ``flat`` None) in chunks."""
        n = int(np.asarray(points["fl"]).size)
        integrator = {"kind": "exact"} if kind == "exact" else self.spec[box]
        pts = {k: np.asarray(points[k], dtype=float) for k in PARAMS}
        batch = content_id(stage, box, integrator, {k: v.round(9) for k, v in pts.items()})
        # chunks of at most CHUNK_POINTS; a batch big enough is shared among the workers (each chunk of a
        # vectorised evaluation costs a fixed ~0.4 s, so only when each gets SPLIT_POINTS of them)
        split = min(self.jobs, n // SPLIT_POINTS[kind])
        chunks = max(1, math.ceil(n / CHUNK_POINTS), split)
        size = math.ceil(n / chunks)
        self.batches[batch] = {
            "stage": stage,
            "box": box,
            "n": chunks,
            "size": size,
            "parts": {},
            "flat": flat,
            "points": pts,
            "meta": meta or {},
        }
        tasks = []
        for c in range(chunks):
            sl = slice(c * size, (c + 1) * size)
            args = {
                **self.base,
                "kind": kind,
                "integrator": integrator,
                "points": {k: v[sl].tolist() for k, v in pts.items()},
            }
            fields = {
                "stage": stage,
                "box": box,
                "batch": batch,
                "chunk": c,
                "chunks": chunks,
                "n_points": int(pts["fl"][sl].size),
            }
            prio = PRIORITY[stage]
            tasks.append(Task(id=content_id(batch, c, chunks), args=args, fields=fields, priority=prio))
        return tasks

    def _batch_part(self, record: dict, payload: Any) -> list[Task]:
        b = self.batches.get(record.get("batch"))
        if b is None or record.get("chunks") != b["n"]:  # a record of an earlier run's batch this run does not derive
            return []
        b["parts"][record["chunk"]] = payload if record.get("success") else None
        if len(b["parts"]) < b["n"]:
            return []
        values = join_parts(b, EXACT_FIELDS if b["stage"] == "exact" else FIELDS)
        return getattr(self, f"_on_{b['stage']}")(b, values)

    # -------------------------------------------------------------------------------------- screen
    def _on_screen(self, b: dict, v: dict[str, np.ndarray]) -> list[Task]:
        box, g = b["box"], self.grids[b["box"]]
        v["flat"] = np.asarray(b["flat"])
        self.screens[box] = v
        tasks = []
        is_region = box in self.boxes
        if is_region:
            st = self.boxes[box]
            self._store(st, v["flat"], v)
            st.from_screen[v["flat"]] = True
            pred = region.predicted_epsilon(g, st.strides, v["d_km"])
            tasks += self._region_wave(st, region.first_wave(pred, st.evaluated, self.sw.threshold_km))
            sub = tuple(idx.size for idx in g.subgrid_indices(st.strides))
        else:
            sub = g.shape
        prob = self.problem
        obj = start_objective(v, prob.objective, prob.fuel_constraint, prob.fuel_soft_weight_per_t2)
        found = find_basins(g, sub, v, obj, self.sw.basin_km, region=is_region)
        merge_into_regions(found, self.grids, self.region_boxes)
        self.basins += found
        todo = [bs for bs in found if bs.status == POLISH]
        if is_region:
            self.profile_basin.setdefault(box, None)
            self.awaiting[box] = {bs.id for bs in todo}
        for bs in todo:
            tasks.append(self._solve("polish", box if is_region else bs.box, bs.best, basin=bs.id))
        return tasks

    def _store(self, st: BoxState, flat: np.ndarray, v: dict[str, np.ndarray]) -> None:
        n = st.grid.size
        for k in FIELDS:
            a = np.asarray(v[k])
            if k not in st.values:
                shape = (n,) + a.shape[1:]
                st.values[k] = np.zeros(shape, dtype=bool) if a.dtype == bool else np.full(shape, np.nan)
            st.values[k][flat] = a
        st.evaluated[flat] = True

    # -------------------------------------------------------------------------------------- region
    def _region_wave(self, st: BoxState, flat: np.ndarray) -> list[Task]:
        if flat.size == 0:
            st.closed = True
            return self._verify(st)
        st.waves.append(int(flat.size))
        return self._evaluate("region", st.grid.name, flat, st.grid.points(flat), meta={"wave": len(st.waves)})

    def _on_region(self, b: dict, v: dict[str, np.ndarray]) -> list[Task]:
        st = self.boxes[b["box"]]
        flat = np.asarray(b["flat"])
        self._store(st, flat, v)
        return self._region_wave(
            st, region.next_wave(st.grid, st.values["epsilon_km"], st.evaluated, self.sw.threshold_km)
        )

    def _verify(self, st: BoxState) -> list[Task]:
        flat = region.to_verify(st.values["epsilon_km"], st.evaluated, self.sw.threshold_km)
        if flat.size == 0:
            st.exact_flat = flat
            st.exact = {k: np.zeros(0) for k in EXACT_FIELDS}
            return self._density_round(st)
        return self._evaluate("exact", st.grid.name, flat, st.grid.points(flat), kind="exact")

    def _on_exact(self, b: dict, v: dict[str, np.ndarray]) -> list[Task]:
        st = self.boxes[b["box"]]
        if b["meta"].get("more"):
            st.exact_flat = np.concatenate([st.exact_flat, np.asarray(b["flat"])])
            st.exact = {k: np.concatenate([st.exact[k], v[k]]) for k in EXACT_FIELDS}
            st.density_done = True
            return []
        st.exact_flat = np.asarray(b["flat"])
        st.exact = v
        return self._density_round(st)

    # ------------------------------------------------------------------------------------- density
    def density_cells(self, st: BoxState) -> dict[str, np.ndarray]:
        """Every cell of the density of a region box: chi2, lat7, fuel error and volume, and what it is
        (``kind``: 0 a screen point with its coarse cell, 1 a grid point, 2 a refined child; ``ref``: the
        grid flat index or the child's number)."""
        g = st.grid
        vol = g.cell_volumes().ravel().copy()
        own = st.evaluated & ~st.replaced
        coarse = g.nearest_in_subgrid(st.strides).ravel()
        free = ~st.evaluated  # unevaluated grid points give their volume to their screen point
        vol_total = vol.copy()
        np.add.at(vol_total, coarse[free], vol[free])
        grid_flat = np.flatnonzero(own)
        kind = np.where(st.from_screen[grid_flat], 0, 1)
        v = st.values
        out = {
            "chi2": np.concatenate([v["chi2"][grid_flat], st.children.values.get("chi2", np.zeros(0))]),
            "lat7_deg": np.concatenate([v["lat7_deg"][grid_flat], st.children.values.get("lat7_deg", np.zeros(0))]),
            "fuel_error_s": np.concatenate(
                [v["fuel_error_s"][grid_flat], st.children.values.get("fuel_error_s", np.zeros(0))]
            ),
            "volume": np.concatenate(
                [
                    np.where(kind == 0, vol_total[grid_flat], vol[grid_flat]),
                    np.prod(st.children.hi - st.children.lo, axis=1),
                ]
            ),
            "kind": np.concatenate([kind, np.full(len(st.children), 2)]),
            "ref": np.concatenate([grid_flat, np.arange(len(st.children))]),
        }
        return out

    def _density_round(self, st: BoxState) -> list[Task]:
        cells = self.density_cells(st)
        mass = dens.masses(cells["chi2"], cells["volume"])
        d = dens.arc7_density(cells["lat7_deg"], mass, self.sw.density_bin_deg)
        if d is None or len(st.rounds) >= MAX_DENSITY_ROUNDS:
            return self._finish_density(st)
        pick = dens.cells_to_refine(mass)
        g = st.grid
        lo, hi, flat_new, replace, blocks = [], [], [], [], []
        coarse = g.nearest_in_subgrid(st.strides).ravel()
        for i in pick:
            kind, ref = int(cells["kind"][i]), int(cells["ref"][i])
            if kind == 0:  # a screen point: first the unevaluated grid points of its coarse cell
                members = np.flatnonzero((coarse == ref) & ~st.evaluated)
                if members.size:
                    flat_new.append(members)
                    continue
            if kind == 2:
                clo, chi = st.children.lo[ref : ref + 1], st.children.hi[ref : ref + 1]
                mask = st.children.split[ref]
            else:
                clo, chi = g.cells([ref])
                mask = self._split_axes(st, ref)
            if not mask.any():  # chi^2 is nearly constant over the cell: it is resolved
                continue
            a, z = split_cells(clo, chi, mask)
            lo.append(a), hi.append(z), replace.append((2 if kind == 2 else 1, ref))
            blocks.append(np.flatnonzero(mask))
        flat_new = np.unique(np.concatenate(flat_new)) if flat_new else np.zeros(0, dtype=np.intp)
        gp = g.points(flat_new)
        lo = np.concatenate(lo) if lo else np.zeros((0, 4))
        hi = np.concatenate(hi) if hi else np.zeros((0, 4))
        child = 0.5 * (lo + hi)
        allp = {k: np.concatenate([gp[k], child[:, d]]) for d, k in enumerate(PARAMS)}
        st.pending_round = {
            "median": d["median_lat_deg"],
            "cells": int(len(pick)),
            "flat": flat_new,
            "lo": lo,
            "hi": hi,
            "replace": replace,
            "blocks": blocks,
        }
        if allp["fl"].size == 0:
            st.pending_round = None
            return self._finish_density(st)
        return self._evaluate("density", g.name, None, allp, meta={"round": len(st.rounds) + 1})

    def _split_axes(self, st: BoxState, ref: int) -> np.ndarray:
        """The axes along which a grid point's cell is halved: where chi^2 changes by more than dens.SPLIT_CHI2 from
        it to an evaluated neighbour over half the step (or where no neighbour is evaluated)."""
        g, chi2 = st.grid, st.values["chi2"]
        idx = g.index([ref])[0]
        mask = np.zeros(len(PARAMS), dtype=bool)
        for d, n in enumerate(g.shape):
            if n < 2:
                continue
            diffs = []
            for step in (-1, 1):
                j = idx.copy()
                j[d] += step
                if 0 <= j[d] < n:
                    f = int(g.flat(j[None, :])[0])
                    if st.evaluated[f] and np.isfinite(chi2[f]):
                        diffs.append(abs(chi2[f] - chi2[ref]) / 2.0)
            mask[d] = (not diffs) or max(diffs) > dens.SPLIT_CHI2
        return mask

    def _on_density(self, b: dict, v: dict[str, np.ndarray]) -> list[Task]:
        st = self.boxes[b["box"]]
        pr = st.pending_round
        nf = pr["flat"].size
        if nf:
            self._store(st, pr["flat"], {k: np.asarray(v[k])[:nf] for k in FIELDS})
        keep = np.ones(len(st.children), dtype=bool)
        for kind, ref in pr["replace"]:
            if kind == 1:
                st.replaced[ref] = True
            else:
                keep[ref] = False
        ch = st.children
        new_vals = {k: np.asarray(v[k])[nf:] for k in ("chi2", "lat7_deg", "fuel_error_s", "epsilon_km")}
        pr["split"] = dens.sibling_masks(new_vals["chi2"], pr["blocks"])
        st.children = Cells(
            params=np.concatenate([ch.params[keep], 0.5 * (pr["lo"] + pr["hi"])]),
            lo=np.concatenate([ch.lo[keep], pr["lo"]]),
            hi=np.concatenate([ch.hi[keep], pr["hi"]]),
            split=np.concatenate([ch.split[keep], pr["split"]]),
            values={k: np.concatenate([ch.values.get(k, np.zeros(0))[keep], new_vals[k]]) for k in new_vals},
        )
        cells = self.density_cells(st)
        d = dens.arc7_density(cells["lat7_deg"], dens.masses(cells["chi2"], cells["volume"]), self.sw.density_bin_deg)
        shift = abs(d["median_lat_deg"] - pr["median"]) if d else math.nan
        st.rounds.append(
            {
                "round": len(st.rounds) + 1,
                "refined_cells": pr["cells"],
                "points": int(v["chi2"].size),
                "median_before_deg": pr["median"],
                "median_lat_deg": d["median_lat_deg"] if d else None,
                "shift_deg": shift,
            }
        )
        st.pending_round = None
        if shift >= self.sw.density_tol_deg:
            return self._density_round(st)
        return self._finish_density(st)

    def _finish_density(self, st: BoxState) -> list[Task]:
        """The density has converged; grid points its refinement evaluated that may be consistent are verified
        (and join the region) before the box is done."""
        more = region.to_verify(st.values["epsilon_km"], st.evaluated, self.sw.threshold_km)
        more = np.setdiff1d(more, st.exact_flat)
        if more.size == 0:
            st.density_done = True
            return []
        return self._evaluate("exact", st.grid.name, more, st.grid.points(more), kind="exact", meta={"more": True})

    # ----------------------------------------------------------------------------------------- NLP
    def _solve(self, stage: str, box: str, params: dict[str, float], **fields) -> Task:
        p = {k: float(params[k]) for k in PARAMS}
        sid = start_id(f"pipeline:{box}", p)
        args = {
            **self.base,
            "kind": "solve",
            "start": {"id": sid, "box": box, "params": p},
            "mu_oracle": STAGE_MU_ORACLE[stage],
        }
        key = self.problem.param_key
        return Task(
            id=sid,
            args=args,
            priority=PRIORITY["solve"],
            fields={"stage": stage, "box": box, "fl": p["fl"], "start": {key(k): v for k, v in p.items()}, **fields},
        )

    def _document(self, record: dict, payload: Any) -> list[Task]:
        """The task that writes the solution document of a solve's optimum (none for a failed solve)."""
        if payload is None or not record.get("success"):
            return []
        keep = ("box", "fl", "basin", "direction", "start")
        args = {**self.base, "kind": "document", "result": payload["nlp"]}
        return [
            Task(
                id=content_id("document", record["id"]),
                args=args,
                priority=PRIORITY["document"],
                fields={
                    "stage": "document",
                    "of": record["stage"],
                    "solve": record["id"],
                    **{k: record[k] for k in keep if k in record},
                },
            )
        ]

    def _on_document(self, record: dict, payload: Any) -> list[Task]:
        if payload is not None:
            self.docs[record["id"]] = payload
        if record.get("of") == "polish":
            self.polish[record.get("basin")] = record
        box, fl = record.get("box"), record.get("fl")
        if (
            box in self.profile
            and fl is not None
            and (record.get("of") == "profile" or self._is_profile_polish(record))
        ):
            self.profile[box][float(fl)] = record
        return []

    def _is_profile_polish(self, record: dict) -> bool:
        best = self.profile_basin.get(record.get("box"))
        return best is not None and record.get("basin") == best.id

    def _on_polish(self, record: dict, payload: Any) -> list[Task]:
        bid = record.get("basin")
        self.polish_solves[bid] = record
        tasks = self._document(record, payload)
        box = record.get("box")
        waiting = self.awaiting.get(box)
        if waiting is None or bid not in waiting:
            return tasks
        waiting.discard(bid)
        if waiting:
            return tasks
        # every basin of the box polished: the profile walks from the best optimum (or the best basin's start)
        mine = [b for b in self.basins if b.region and b.box == box and b.status == POLISH]
        ok = [b for b in mine if self.polish_solves.get(b.id, {}).get("success")]
        best = min(ok, key=lambda b: self.polish_solves[b.id]["objective"]) if ok else (mine[0] if mine else None)
        self.profile_basin[box] = best
        if best is None:
            return tasks
        rec = self.polish_solves[best.id]
        f0 = float(best.best["fl"])
        self.profile_solves[box][f0] = rec
        doc = self.polish.get(best.id)
        if doc is not None:  # its document came in first (a resumed run)
            self.profile[box][f0] = doc
        elif not rec.get("success"):
            self.profile[box][f0] = rec
        start = _optimum(rec) or best.best
        up, down = walk(self.grids[box].axes["fl"], f0)
        for direction, fls in (("up", up), ("down", down)):
            if fls:
                tasks.append(self._solve("profile", box, {**start, "fl": fls[0]}, direction=direction))
        return tasks

    def _on_profile(self, record: dict, payload: Any) -> list[Task]:
        box, fl = record.get("box"), float(record.get("fl"))
        if record.get("status") == SOLVER_FAILED and not record.get("fallback"):
            # IPOPT lost its way from the neighbour's optimum: once more from the best grid point at this FL
            return [
                self._solve(
                    "profile", box, self._fallback_start(box, fl), direction=record.get("direction"), fallback=True
                )
            ]
        self.profile_solves[box][fl] = record
        if not record.get("success"):
            self.profile[box][fl] = record  # no document: the solve's record says why
        tasks = self._document(record, payload)
        best = self.profile_basin.get(box)
        if best is None:
            return tasks
        up, down = walk(self.grids[box].axes["fl"], fl)
        rest = up if record.get("direction") == "up" else down
        if rest:
            start = self._predicted(box, record) or self._last_optimum(box, fl, record.get("direction")) or best.best
            tasks.append(self._solve("profile", box, {**start, "fl": rest[0]}, direction=record.get("direction")))
        return tasks

    def _predicted(self, box: str, record: dict) -> dict[str, float] | None:
        """The start of the walk's next FL from the optimum of ``record`` (its neighbour): that optimum moved on
        by the change of the optimum over the walk's last step, when the FL before it has one too (a secant
        predictor of the continuation in FL: 6-8 IPOPT iterations instead of 7-22 from the optimum itself,
        docs/performance.md); the move is kept within the parameters' bounds."""
        here = _optimum(record)
        if here is None:
            return None
        fl, up = float(record["fl"]), record.get("direction") == "up"
        before = [f for f in self.profile_solves[box] if (f < fl if up else f > fl)]
        prev = _optimum(self.profile_solves[box][max(before) if up else min(before)]) if before else None
        if prev is None:
            return here
        out = dict(here)
        for k in ("ttt_min", "tk_deg", "speed"):
            b = self.problem.bounds[k]
            out[k] = float(np.clip(2.0 * here[k] - prev[k], b.lower, b.upper))
        return out

    def _fallback_start(self, box: str, fl: float) -> dict[str, float]:
        """A second start at ``fl``: the evaluated grid point of the nearest FL with the lowest epsilon (with a
        hard fuel constraint: of the consistent ones, the one whose fuel error is smallest), else the problem's
        start."""
        st = self.boxes.get(box)
        start = {**self.problem.default_start(), "fl": fl}
        if st is None or not np.any(st.evaluated) or "epsilon_km" not in st.values:
            return start
        flat = np.flatnonzero(st.evaluated)
        pts = st.grid.points(flat)
        near = np.abs(pts["fl"] - fl)
        keep = near == near.min()
        flat, eps = flat[keep], st.values["epsilon_km"][flat[keep]]
        ok = np.isfinite(eps)
        if not np.any(ok):
            return start
        score = np.where(ok, eps, np.inf)
        if self.problem.fuel_constraint == "hard":
            consistent = ok & (eps <= self.sw.threshold_km)
            if np.any(consistent):
                score = np.where(consistent, np.abs(st.values["fuel_error_s"][flat]), np.inf)
        best = st.grid.points(flat[[int(np.nanargmin(score))]])
        return {**{k: float(best[k][0]) for k in PARAMS}, "fl": fl}

    def _last_optimum(self, box: str, fl: float, direction: str) -> dict[str, float] | None:
        """The optimum nearest to ``fl`` on the way the walk came (the polish's at its end)."""
        solves = self.profile_solves[box]
        for f in sorted(solves, reverse=(direction == "up")):
            if (f < fl if direction == "up" else f > fl) and (o := _optimum(solves[f])):
                return o
        return None

    # ------------------------------------------------------------------------------------------ state
    @property
    def done(self) -> bool:
        return all(st.density_done for st in self.boxes.values())

    def merged_basins(self) -> list[Basin]:
        return [b for b in self.basins if b.status == MERGED]


def _optimum(record: dict) -> dict[str, float] | None:
    if not record.get("success") or not record.get("optimum"):
        return None
    o = record["optimum"]
    speed = o[speed_key_of(o)]
    return {"ttt_min": o["ttt_min"], "tk_deg": o["tk_unwrapped_deg"], "speed": speed, "fl": o["fl"]}
