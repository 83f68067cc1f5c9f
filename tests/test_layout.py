"""The test layout mirrors the package (DESIGN.md): tests/solver/test_<module>.py for each
module of workbench/solver, and test file names unique across tests/ (the test folders are
not packages, so pytest imports every test file by its base name: two files of one name in
two folders stop the collection)."""

from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# solver modules that have no mirrored test module yet (their behaviour is tested through
# the modules that use them); a new module comes with its test, and this list only shrinks
WITHOUT_OWN_TEST = {"frequency", "inversion", "metrics", "partition"}


def test_test_file_names_are_unique():
    names = Counter(p.name for p in (ROOT / "tests").rglob("test_*.py"))
    assert not [n for n, c in names.items() if c > 1]


def test_every_solver_subpackage_module_has_its_mirrored_test_module():
    """workbench/solver/PKG/MODULE.py <-> tests/solver/PKG/test_MODULE.py."""
    missing = []
    for pkg in (ROOT / "workbench" / "solver").iterdir():
        if not (pkg / "__init__.py").is_file():
            continue
        for p in pkg.glob("*.py"):
            if (
                p.stem != "__init__"
                and not (ROOT / "tests" / "solver" / pkg.name / f"test_{p.stem}.py").is_file()
            ):
                missing.append(f"{pkg.name}/{p.name}")
    assert not missing, f"modules without their mirrored test: {missing}"


def test_every_solver_module_has_its_mirrored_test_module():
    modules = {p.stem for p in (ROOT / "workbench" / "solver").glob("*.py") if p.stem != "__init__"}
    tested = {p.stem.removeprefix("test_") for p in (ROOT / "tests" / "solver").glob("test_*.py")}
    missing = modules - tested
    new = sorted(missing - WITHOUT_OWN_TEST)
    assert not new, f"solver modules without tests/solver/test_<module>.py: {new}"
