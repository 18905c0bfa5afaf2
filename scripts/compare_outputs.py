"""Compare the outputs of two runs of the same commands: every JSON, GeoJSON, CSV and Markdown file of BEFORE
against the file of the same name under AFTER.

JSON is compared parsed: key order is reported but not a difference, a number written as an integer in one and
as the same float in the other is reported but not a difference, and the keys that measure the machine rather
than the result (times and dates, see VOLATILE) are skipped.  Tables are compared as text.  Exit status 1 when a
file differs or is missing.

    python scripts/compare_outputs.py out/before out/after [--alias /old/checkout /new/checkout]

``--alias A B`` reads the text A in a string of BEFORE as B (the two runs' checkouts, where a path points into
the package, such as the packaged handshake table).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

VOLATILE = {"created_utc", "solve_time_s", "build_time_s", "wall_time_s", "task_time_s", "cpu_time_s"}
SUFFIXES = (".json", ".geojson", ".csv", ".md")


class Diff:
    def __init__(self, ignore: set[str], aliases: list[tuple[str, str]]):
        self.ignore = ignore
        self.aliases = aliases
        self.faults: list[str] = []
        self.reordered = 0
        self.int_float = 0

    def walk(self, a, b, where: str) -> None:
        if isinstance(a, dict) and isinstance(b, dict):
            keys_a = [k for k in a if k not in self.ignore]
            keys_b = [k for k in b if k not in self.ignore]
            for k in keys_a:
                if k not in b:
                    self.faults.append(f"{where}.{k}: only before")
            for k in keys_b:
                if k not in a:
                    self.faults.append(f"{where}.{k}: only after")
            common = [k for k in keys_a if k in b]
            if common != [k for k in keys_b if k in a]:
                self.reordered += 1
            for k in common:
                self.walk(a[k], b[k], f"{where}.{k}")
        elif isinstance(a, list) and isinstance(b, list):
            if len(a) != len(b):
                self.faults.append(f"{where}: {len(a)} items before, {len(b)} after")
            for i, (x, y) in enumerate(zip(a, b, strict=False)):
                self.walk(x, y, f"{where}[{i}]")
        elif _number(a) and _number(b):
            if a != b:
                self.faults.append(f"{where}: {a!r} before, {b!r} after")
            elif type(a) is not type(b):
                self.int_float += 1
        elif isinstance(a, str) and isinstance(b, str):
            for old, new in self.aliases:
                a = a.replace(old, new)
            if a != b:
                self.faults.append(f"{where}: {_short(a)} before, {_short(b)} after")
        elif a != b or type(a) is not type(b):
            self.faults.append(f"{where}: {_short(a)} before, {_short(b)} after")


def _number(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _short(v) -> str:
    t = json.dumps(v)
    return t if len(t) <= 80 else t[:77] + "..."


def compare_file(before: Path, after: Path, ignore: set[str], aliases=()) -> tuple[list[str], str]:
    if not after.is_file():
        return ["missing after"], ""
    if before.suffix in (".json", ".geojson"):
        d = Diff(ignore, list(aliases))
        d.walk(json.loads(before.read_text()), json.loads(after.read_text()), "$")
        notes = []
        if d.reordered:
            notes.append(f"key order differs in {d.reordered} object(s)")
        if d.int_float:
            notes.append(f"{d.int_float} number(s) written as int in one, float in the other")
        return d.faults, "; ".join(notes)
    return ([] if before.read_text() == after.read_text() else ["text differs"]), ""


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("before", type=Path)
    ap.add_argument("after", type=Path)
    ap.add_argument("--ignore", nargs="*", default=[], help="more keys to skip (besides the times)")
    ap.add_argument("--show", type=int, default=10, help="differences shown per file")
    ap.add_argument("--alias", nargs=2, action="append", default=[], metavar=("BEFORE", "AFTER"))
    args = ap.parse_args(argv)
    ignore = VOLATILE | set(args.ignore)
    files = sorted(p for p in args.before.rglob("*") if p.suffix in SUFFIXES and p.is_file())
    bad = 0
    for f in files:
        rel = f.relative_to(args.before)
        faults, notes = compare_file(f, args.after / rel, ignore, args.alias)
        bad += bool(faults)
        print(f"{rel}: {'DIFFERS' if faults else 'identical'}" + (f" ({notes})" if notes else ""))
        for line in faults[: args.show]:
            print(f"    {line}")
        if len(faults) > args.show:
            print(f"    ... {len(faults) - args.show} more")
    print(f"{len(files)} file(s) compared, {bad} differ(s); skipped keys: {', '.join(sorted(ignore))}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
