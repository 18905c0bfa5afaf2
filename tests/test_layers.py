"""The package's layers: imports run one way only, and no module grows past 600 lines.

core -> models -> weather / inputs / results -> nlp -> search / bfolat -> export -> plot -> cli; a module may import
its own subpackage and the layers below it, never a layer above or beside it (lazy imports inside functions count).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from .conftest import ROOT

PKG = ROOT / "src" / "mh370nlp"
LAYER = {
    "core": 0,
    "models": 1,
    "weather": 2,
    "inputs": 2,
    "results": 2,
    "nlp": 3,
    "search": 4,
    "bfolat": 4,
    "export": 5,
    "plot": 6,
    "cli": 7,
}
MAX_LINES = 600


def _modules() -> list[Path]:
    return sorted(p for p in PKG.rglob("*.py") if len(p.relative_to(PKG).parts) > 1)


def _imported_subpackages(path: Path) -> set[str]:
    rel = path.relative_to(PKG).parts
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level > 0:
            base = list(rel[:-1])[: len(rel) - node.level]
            target = base + (node.module.split(".") if node.module else [])
            if target:
                out.add(target[0])
            else:  # from .. import x: x is a subpackage or a name of the package's top
                out |= {a.name for a in node.names if (PKG / a.name).is_dir()} or {"(top)"}
        elif isinstance(node, ast.ImportFrom | ast.Import):
            names = [node.module] if isinstance(node, ast.ImportFrom) else [a.name for a in node.names]
            for name in names:
                if name and name.startswith("mh370nlp"):
                    parts = name.split(".")
                    out.add(parts[1] if len(parts) > 1 else "(top)")
    return out


def test_every_subpackage_has_a_layer():
    subs = {p.name for p in PKG.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    assert subs == set(LAYER)


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(PKG)))
def test_imports_run_one_way(path):
    own = path.relative_to(PKG).parts[0]
    bad = sorted(t for t in _imported_subpackages(path) - {own} if t == "(top)" or LAYER.get(t, 99) >= LAYER[own])
    assert not bad, f"{path.relative_to(PKG)} (layer {own}) imports {bad}"


@pytest.mark.parametrize("path", sorted(PKG.rglob("*.py")), ids=lambda p: str(p.relative_to(PKG)))
def test_no_module_over_600_lines(path):
    assert len(path.read_text().splitlines()) <= MAX_LINES
