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
    assert f"{len(_contracts())} kept, 0 broken" in res.stdout


def _contracts() -> list[dict]:
    import tomllib

    return tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["importlinter"]["contracts"]


#: One import that breaks each contract, and the start of the contract's name.
BREAKS = [
    # the numerical core importing the command line, an upward import
    ("core/records/samples.py", "gyrocompass.cli.main", "Layers"),
    # io and devices stand side by side (the layer order alone once let io import devices)
    ("io/recording_writer.py", "gyrocompass.devices.interfaces", "Layers"),
    # the core never opens a file format or draws
    ("core/physics/earth.py", "pyarrow", "The numerical core"),
    ("core/physics/tilt.py", "matplotlib", "The numerical core"),
    # an experiment never asks for the simulator, a driver or the rig kinds, never writes a file
    ("experiments/seek.py", "gyrocompass.devices.sim.world", "Experiments are written"),
    ("experiments/sweep.py", "gyrocompass.devices.rig_kinds", "Experiments are written"),
    ("experiments/base.py", "gyrocompass.io.recordings", "Experiments are written"),
    # an analysis never reaches into a protocol's module
    ("analysis/replay.py", "gyrocompass.experiments.measuring", "Analyses read sessions"),
    ("analysis/report.py", "gyrocompass.experiments.seek", "Analyses read sessions"),
    # an analysis never touches a device (the simulator's truth comes through the rig registry)
    ("analysis/scoring.py", "gyrocompass.devices.sim.world", "Analyses never touch"),
    # the sessions never draw or print
    ("sessions/store.py", "click", "Sessions record"),
]


def test_every_contract_has_an_import_that_breaks_it():
    # a contract added without a case here fails (and each case is run below)
    names = [c["name"] for c in _contracts()]
    uncovered = [n for n in names if not any(n.startswith(b[2]) for b in BREAKS)]
    assert not uncovered, uncovered
    assert all(sum(n.startswith(b[2]) for n in names) == 1 for b in BREAKS)


def test_every_protocol_module_is_closed_to_the_analyses():
    # a protocol added to experiments/ is an internal of the analyses' contract from its first day
    public = {"__init__", "base", "registry"}
    modules = {f"gyrocompass.experiments.{p.stem}" for p in (PACKAGE / "experiments").glob("*.py")
               if p.stem not in public}
    closed = next(set(c["forbidden_modules"]) for c in _contracts() if c["name"].startswith("Analyses read sessions"))
    assert modules <= closed, sorted(modules - closed)


@pytest.mark.parametrize("module,imported,contract", BREAKS)
def test_the_import_check_catches_a_forbidden_import(tmp_path, module, imported, contract):
    # the same check on a copy with the import added must fail, naming the import and the contract
    shutil.copytree(PACKAGE, tmp_path / "gyrocompass", ignore=shutil.ignore_patterns("__pycache__"))
    bad = tmp_path / "gyrocompass" / module
    bad.write_text(bad.read_text() + f"\nimport {imported}  # noqa\n")
    res = _lint_imports(tmp_path)
    out = " ".join(res.stdout.split())
    assert res.returncode != 0, out[-2000:]
    source = "gyrocompass." + module.removesuffix(".py").replace("/", ".")
    assert f"{source} -> {imported}" in out
    name = next(" ".join(c["name"].split()) for c in _contracts() if c["name"].startswith(contract))
    assert f"{name} BROKEN" in out, out[-2000:]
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
