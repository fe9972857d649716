"""Package faces: no module imports ``ilccf_cli.X._y`` from outside X, and imports run downward.

Each subpackage exports what the others use from its ``__init__``; a private module (or a
private name) is used only inside its own package. The layers (docs: Architecture) are checked
too: a package imports only packages on a lower floor.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "ilccf_cli"

#: Floors, top down; a package may import only the packages of lower floors (and its own).
FLOORS: dict[str, int] = {
    "cli": 12,
    "api": 11,
    "sweep": 10,
    "report": 9,
    "analysis": 8,
    "experiment": 7,
    "designs": 6,
    "plant": 5,
    "scenario": 4,
    "config": 3,
    "path": 3,
    "learning": 2,
    "fuzzy": 2,
    "robot": 2,
    "storage": 2,
    "errors": 1,
    "_signals": 1,
    "_entry": 13,
}


def _imports(file: Path) -> list[tuple[int, str, list[str]]]:
    """(line, module, imported names) of every ``ilccf_cli`` import in ``file``."""
    out = []
    for node in ast.walk(ast.parse(file.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("ilccf_cli"):
            out.append((node.lineno, node.module, [a.name for a in node.names]))
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("ilccf_cli"):
                    out.append((node.lineno, alias.name, []))
    return out


def _package(file: Path) -> str:
    parts = file.relative_to(SRC).with_suffix("").parts
    return parts[0]


def _private_imports() -> list[str]:
    found = []
    for file in sorted(SRC.rglob("*.py")):
        own = _package(file)
        for line, module, names in _imports(file):
            parts = module.split(".")
            where = f"{file.relative_to(SRC.parent)}:{line}"
            if len(parts) >= 3 and parts[2].startswith("_") and parts[1] != own:
                found.append(f"{where}: {module}")
            if len(parts) == 2 and parts[1] != own:
                found += [f"{where}: {module}.{n}" for n in names if n.startswith("_")]
    return found


@pytest.mark.slow
def test_no_private_module_or_name_is_imported_from_outside_its_package() -> None:
    found = _private_imports()
    assert found == [], f"{len(found)} cross-package private imports:\n" + "\n".join(found)


def test_the_check_finds_a_private_import(tmp_path: Path) -> None:
    package = tmp_path / "ilccf_cli" / "cli"
    package.mkdir(parents=True)
    (package / "_x.py").write_text("from ilccf_cli.experiment._run import run\n")
    globals()["SRC"], saved = tmp_path / "ilccf_cli", SRC
    try:
        assert _private_imports() == ["ilccf_cli/cli/_x.py:1: ilccf_cli.experiment._run"]
    finally:
        globals()["SRC"] = saved


@pytest.mark.slow
def test_every_import_runs_down_the_floors() -> None:
    upward = []
    for file in sorted(SRC.rglob("*.py")):
        own = _package(file)
        if own == "__init__":
            continue
        for line, module, _ in _imports(file):
            parts = module.split(".")
            if len(parts) < 2:
                continue
            other = parts[1]
            if other != own and FLOORS[other] >= FLOORS[own]:
                upward.append(f"{file.relative_to(SRC.parent)}:{line}: {own} -> {other}")
    assert upward == [], "imports that do not run downward:\n" + "\n".join(upward)
