"""The pinned requirement files against pyproject.toml and the code (issue 18 item 9, issue 21 item 3).

Every third-party module that ``src/`` imports is declared in pyproject.toml; each lock pins exactly what its part
needs, transitively (requirements.txt: the dependencies of ``pip install .``; requirements-plot.txt: the plot
extra; requirements-dev.txt: the dev extra with dask and grib), and nothing twice.  The requirements of a package
are read from the installed metadata (``importlib.metadata``), so this runs in the environment ``make install``
builds from these files.
"""

from __future__ import annotations

import ast
import sys
import tomllib
from importlib.metadata import PackageNotFoundError, distribution, packages_distributions

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

from .conftest import ROOT

LOCKS = {"runtime": "requirements.txt", "plot": "requirements-plot.txt", "dev": "requirements-dev.txt"}
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]


def pins(path) -> dict[str, str]:
    """The ``name==version`` lines of one file (its ``-r`` includes are the other files' business)."""
    out = {}
    for line in (ROOT / path).read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if not line or line.startswith("-r "):
            continue
        name, sep, ver = line.partition("==")
        assert sep and ver, f"{path}: '{line}' is not pinned with =="
        key = canonicalize_name(name)
        assert key not in out, f"{path}: {name} pinned twice"
        out[key] = ver
    return out


def closure(requirements: list[str]) -> set[str]:
    """The distributions ``requirements`` need, transitively, their extras and environment markers applied."""
    seen: set[tuple[str, frozenset]] = set()
    stack = [Requirement(r) for r in requirements]
    while stack:
        req = stack.pop()
        key = (canonicalize_name(req.name), frozenset(req.extras))
        if key in seen or (req.marker is not None and not req.marker.evaluate({"extra": ""})):
            continue
        seen.add(key)
        try:
            dist = distribution(req.name)
        except PackageNotFoundError:
            pytest.fail(f"{req.name} is required but not installed: run make install")
        for text in dist.requires or []:
            sub = Requirement(text)
            if sub.marker is None or any(sub.marker.evaluate({"extra": e}) for e in req.extras or {""}):
                stack.append(Requirement(str(sub).split(";")[0]))
    return {name for name, _ in seen}


def own_extras(names: list[str]) -> list[str]:
    """An extra's requirements with ``mh370nlp[a,b]`` replaced by the requirements of extras a and b."""
    out = []
    for text in names:
        req = Requirement(text)
        if canonicalize_name(req.name) == "mh370nlp":
            out += own_extras([r for e in sorted(req.extras) for r in PYPROJECT["optional-dependencies"][e]])
        else:
            out.append(text)
    return out


def test_pins_are_exact_and_each_in_one_file():
    seen: dict[str, str] = {}
    for path in LOCKS.values():
        for name in pins(path):
            assert name not in seen, f"{name} is pinned in {seen[name]} and {path}"
            seen[name] = path


def test_each_lock_pins_what_its_part_needs_and_nothing_else():
    extras = PYPROJECT["optional-dependencies"]
    runtime = closure(PYPROJECT["dependencies"])
    plot = closure(extras["plot"]) - runtime
    dev = closure(own_extras(extras["dev"])) - runtime - plot
    for part, need in (("runtime", runtime), ("plot", plot), ("dev", dev)):
        have = set(pins(LOCKS[part]))
        assert have == need, f"{LOCKS[part]}: unneeded {sorted(have - need)}, missing {sorted(need - have)}"


def test_the_dev_extra_holds_the_test_extras():
    dev = {canonicalize_name(Requirement(r).name) for r in own_extras(PYPROJECT["optional-dependencies"]["dev"])}
    assert {"pytest", "ruff", "hypothesis", "dask", "cfgrib", "matplotlib"} <= dev


def _imported_modules() -> set[str]:
    out = set()
    for path in (ROOT / "src" / "mh370nlp").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                out |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                out.add(node.module.split(".")[0])
    return out - set(sys.stdlib_module_names) - {"mh370nlp"}


def test_every_third_party_import_of_the_package_is_declared():
    """Declared: named in the dependencies or an extra, or brought by an extra of one (``dask[distributed]``)."""
    declared = set()
    for text in PYPROJECT["dependencies"] + [r for rs in PYPROJECT["optional-dependencies"].values() for r in rs]:
        req = Requirement(text)
        declared.add(canonicalize_name(req.name))
        if req.extras and canonicalize_name(req.name) != "mh370nlp":
            declared |= closure([text]) - closure([req.name])
    dists = packages_distributions()
    undeclared = {
        module: dists.get(module)
        for module in _imported_modules()
        if not {canonicalize_name(d) for d in dists.get(module, [module])} & declared
    }
    assert not undeclared, f"src/ imports modules that pyproject.toml does not declare: {undeclared}"
