"""The layout: tests mirror the package (tests/solver/PKG/test_MODULE.py <-> solver/PKG/MODULE.py,
DESIGN.md), test file names are unique across tests/ (the test folders are not packages, so
pytest imports every test file by its base name: two files of one name in two folders stop the
collection), and every solver file is a room a newcomer can read: under 600 lines, opening with
a one-line docstring."""

import ast
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SOLVER = ROOT / "workbench" / "solver"
MAX_LINES = 600

# solver modules tested only through the modules that use them; a new module comes with its
# test, and this list only shrinks
WITHOUT_OWN_TEST: set[str] = set()


def _modules():
    return sorted(p for p in SOLVER.rglob("*.py") if "__pycache__" not in p.parts)


def test_test_file_names_are_unique():
    names = Counter(p.name for p in (ROOT / "tests").rglob("test_*.py"))
    assert not [n for n, c in names.items() if c > 1]


def test_every_solver_module_has_its_mirrored_test_module():
    """workbench/solver/PKG/MODULE.py <-> tests/solver/PKG/test_MODULE.py, at any depth."""
    missing = []
    for p in _modules():
        rel = p.relative_to(SOLVER)
        if p.stem == "__init__" or rel.with_suffix("").as_posix() in WITHOUT_OWN_TEST:
            continue
        if not (ROOT / "tests" / "solver" / rel.parent / f"test_{p.stem}.py").is_file():
            missing.append(rel.as_posix())
    assert not missing, f"modules without their mirrored test: {missing}"
    stale = [m for m in WITHOUT_OWN_TEST if not (SOLVER / f"{m}.py").is_file()]
    assert not stale, f"WITHOUT_OWN_TEST names modules that are gone: {stale}"


def test_the_solver_has_no_loose_modules_and_its_subpackages_say_what_they_hold():
    loose = [p.name for p in SOLVER.glob("*.py") if p.name != "__init__.py"]
    assert loose == [], "every solver module lives in the subpackage of its step"
    for pkg in sorted(p for p in SOLVER.rglob("*") if p.is_dir() and p.name != "__pycache__"):
        init = pkg / "__init__.py"
        assert init.is_file(), f"{pkg.relative_to(ROOT)} is not a package"
        doc = ast.get_docstring(ast.parse(init.read_text())) or ""
        for mod in pkg.glob("*.py"):
            if mod.stem != "__init__":
                assert f"``{mod.stem}``" in doc, (
                    f"{init.relative_to(ROOT)} does not name {mod.stem}"
                )


def test_no_solver_file_is_over_600_lines():
    long = {
        p.relative_to(SOLVER).as_posix(): n
        for p in _modules()
        if (n := len(p.read_text().splitlines())) > MAX_LINES
    }
    assert not long, f"over {MAX_LINES} lines: {long}"


def test_every_solver_file_opens_with_a_one_line_docstring():
    bad = []
    for p in _modules():
        tree = ast.parse(p.read_text())
        first = tree.body[0] if tree.body else None
        doc = ast.get_docstring(tree, clean=False)
        if (
            doc is None
            or not isinstance(first, ast.Expr)
            or first.lineno != 1
            or not doc.split("\n", 1)[0].strip()
            or len(doc.split("\n", 1)[0]) > 97
            or (doc.count("\n") and doc.split("\n", 2)[1].strip())
        ):
            bad.append(p.relative_to(SOLVER).as_posix())
    assert not bad, f"not opened by a one-line docstring (a summary line, then a blank): {bad}"
