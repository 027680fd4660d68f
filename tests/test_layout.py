"""Repository rules, written as tests (after stumpy's repository checks)."""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("synth", "posture", "glottis", "tract", "corpora")
PHYSICS = ("posture", "glottis", "tract")


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.add(node.module.split(".")[0])
    return out


def _files(pkg):
    return sorted((ROOT / pkg).rglob("*.py"))


def test_physics_packages_never_import_each_other_or_synth():
    for pkg in PHYSICS + ("corpora",):
        forbidden = (set(PHYSICS) | {"synth"}) - {pkg}
        if pkg == "corpora":
            forbidden = set(PHYSICS) | {"synth"}
        for f in _files(pkg):
            bad = _imports(f) & forbidden
            assert not bad, f"{f.relative_to(ROOT)} imports {bad}"


def test_only_the_display_module_imports_matplotlib():
    for pkg in PACKAGES:
        for f in _files(pkg):
            if f == ROOT / "synth" / "display.py":
                continue
            assert "matplotlib" not in _imports(f), f"{f.relative_to(ROOT)} imports matplotlib"


def test_parameter_field_helpers_are_identical_copies():
    texts = {p: (ROOT / p / "_fields.py").read_text() for p in PHYSICS}
    assert len(set(texts.values())) == 1


def test_every_numba_kernel_caches_its_compilation():
    for pkg in PACKAGES:
        for f in _files(pkg):
            for m in re.finditer(r"@(?:numba\.)?(njit|jit)\b(\([^)]*\))?", f.read_text()):
                assert m.group(2) and "cache=True" in m.group(2), f"{f.relative_to(ROOT)}: {m.group(0)}"
