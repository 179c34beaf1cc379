"""The house's rules as checks: imports point down, the types hold, every public function says
what it does, nothing is pickled."""

from __future__ import annotations

import ast
import inspect
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
PACKAGE = REPO / "src" / "gyrocompass"
BIN = Path(sys.executable).parent


def _lint_imports(src_root: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(src_root)}
    return subprocess.run([str(BIN / "lint-imports"), "--config", str(REPO / "pyproject.toml"), "--no-cache"],
                          cwd=src_root, env=env, capture_output=True, text=True, timeout=300)


def test_imports_point_down():
    res = _lint_imports(REPO / "src")
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-2000:]
    assert "2 kept, 0 broken" in res.stdout


@pytest.mark.parametrize("module,imported", [
    # the numerical core importing the command line: an upward import
    ("core/samples.py", "gyrocompass.cli.main"),
    # io and devices stand side by side: a recording writer that names a device's type (the layer
    # order alone let io import devices, and it did: GyroBlock, the rig kinds)
    ("io/recording_writer.py", "gyrocompass.devices.interfaces"),
])
def test_the_import_check_catches_a_forbidden_import(tmp_path, module, imported):
    # the same check on a copy with the import added must fail, naming it
    shutil.copytree(PACKAGE, tmp_path / "gyrocompass", ignore=shutil.ignore_patterns("__pycache__"))
    bad = tmp_path / "gyrocompass" / module
    bad.write_text(bad.read_text() + f"\nimport {imported}  # noqa\n")
    res = _lint_imports(tmp_path)
    assert res.returncode != 0 and "BROKEN" in res.stdout
    source = "gyrocompass." + module.removesuffix(".py").replace("/", ".")
    assert f"{source} -> {imported}" in res.stdout


@pytest.mark.slow
def test_the_package_type_checks():
    res = subprocess.run([sys.executable, "-m", "mypy", "--config-file", str(REPO / "pyproject.toml"),
                          "--cache-dir", str(REPO / ".mypy_cache")], cwd=REPO, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stdout[-4000:]


def _public_definitions():
    for path in sorted(PACKAGE.rglob("*.py")):
        tree = ast.parse(path.read_text())
        yield path, None, tree

        def walk(node, prefix):
            for child in ast.iter_child_nodes(node):
                if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)) and not child.name.startswith("_"):
                    yield path, prefix + child.name, child
                    if isinstance(child, ast.ClassDef):
                        yield from walk(child, prefix + child.name + ".")

        yield from walk(tree, "")


def test_every_module_and_public_definition_has_a_docstring():
    missing = [f"{p.relative_to(REPO)}:{name or 'module'}" for p, name, node in _public_definitions()
               if not ast.get_docstring(node)]
    assert not missing, missing


def test_device_interfaces_have_numpydoc_docstrings():
    from numpydoc.validate import validate

    import gyrocompass.devices.interfaces as m

    # no docstring, no summary, parameters not documented or unknown, returns not documented
    enforced = {"GL08", "SS01", "PR01", "PR02", "PR07", "RT01", "RT02", "RT03"}
    problems = []
    for cname in ("Clock", "Gyro", "Stage", "Rig", "GyroBlock"):
        for name, obj in vars(getattr(m, cname)).items():
            if name.startswith("_") or not (inspect.isfunction(obj) or isinstance(obj, (property, staticmethod))):
                continue
            errors = validate(f"gyrocompass.devices.interfaces.{cname}.{name}")["errors"]
            problems += [f"{cname}.{name}: {code} {msg}" for code, msg in errors if code in enforced]
    assert not problems, problems


def test_nothing_in_the_package_pickles():
    users = [str(p.relative_to(REPO)) for p in PACKAGE.rglob("*.py") if "pickle" in p.read_text()]
    assert not users, users
