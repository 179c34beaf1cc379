"""What a user installs: the wheel and the sdist carry every file the package needs, and the
installed wheel works in a fresh virtual environment with no source tree anywhere on its path.

The editable install that ``make`` uses reads the sensor presets straight from ``src/``, so only
an install of the built wheel can show that they were shipped (issue 9: they were not).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import tarfile
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
PACKAGE = REPO / "src" / "gyrocompass"


def _source_copy(dest: Path) -> Path:
    """The files of the working tree a build sees (tracked and new, not ignored), copied out so
    that building leaves no ``build/`` or ``egg-info`` behind in the checkout."""
    try:
        names = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=REPO, check=True,
                               capture_output=True, text=True).stdout.splitlines()
    except (OSError, subprocess.CalledProcessError):
        names = [str(p.relative_to(REPO)) for p in REPO.rglob("*") if p.is_file() and ".venv" not in p.parts]
    for name in names:
        src = REPO / name
        if src.is_file():
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / name)
    return dest


def _package_data_files() -> set[str]:
    """Every non-Python file under the package, as a path inside the wheel."""
    return {p.relative_to(REPO / "src").as_posix() for p in PACKAGE.rglob("*")
            if p.is_file() and p.suffix not in (".py", ".pyc") and "__pycache__" not in p.parts}


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    work = tmp_path_factory.mktemp("build")
    src = _source_copy(work / "src")
    out = work / "dist"
    out.mkdir()
    # PEP 517 through the pinned setuptools (no build isolation: no download at test time)
    code = ("import sys; out = sys.argv[1]; from setuptools import build_meta as b; "
            "print(b.build_wheel(out)); print(b.build_sdist(out))")
    res = subprocess.run([sys.executable, "-c", code, str(out)], cwd=src, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    wheel = next(out.glob("*.whl"))
    sdist = next(out.glob("*.tar.gz"))
    return wheel, sdist, work


def test_the_wheel_and_the_sdist_carry_every_package_file(built):
    wheel, sdist, _ = built
    need = _package_data_files()
    assert any(n.endswith("scc1300-d02.toml") for n in need)  # the presets exist to be shipped
    in_wheel = set(zipfile.ZipFile(wheel).namelist())
    assert need <= in_wheel, sorted(need - in_wheel)
    with tarfile.open(sdist) as tf:
        in_sdist = {n.split("/", 1)[1] for n in tf.getnames() if "/" in n}
    assert {f"src/{n}" for n in need} <= in_sdist, sorted({f"src/{n}" for n in need} - in_sdist)
    assert "requirements.lock" in in_sdist


@pytest.mark.slow
def test_the_installed_wheel_runs_every_command(built, tmp_path):
    wheel, _, work = built
    venv = work / "venv"
    # no pip of its own (ensurepip costs 3.5 s of CPU): this interpreter's pip installs into it
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=300)
    pip = [sys.executable, "-m", "pip", "--python", str(venv / "bin" / "python"), "install", "--quiet",
           "--disable-pip-version-check", "--no-deps"]
    # the pinned dependencies are the ones this interpreter runs (requirements.lock), reached
    # through a path line at the end of the new environment's sys.path: a path line, not a site
    # directory, so the editable install's own .pth files there are never read, and the wheel
    # installed into the new environment comes first.  (Installing the lock's 800 MB again costs
    # 20 s of CPU and tests pip, not the wheel.)
    ours = sysconfig.get_paths()["purelib"]
    theirs = subprocess.run([str(venv / "bin" / "python"), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                            check=True, capture_output=True, text=True).stdout.strip()
    (Path(theirs) / "zz_pinned_dependencies.pth").write_text(ours + "\n")
    res = subprocess.run(pip + [str(wheel)], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    cwd = tmp_path  # outside the checkout: nothing of src/ can be picked up from the working directory

    def gc(*args, timeout=600):
        return subprocess.run([str(venv / "bin" / "gyrocompass"), *args], cwd=cwd, env=env, capture_output=True,
                              text=True, timeout=timeout)

    where = subprocess.run([str(venv / "bin" / "python"), "-c", "import gyrocompass, sys; print(gyrocompass.__file__); "
                            "print(all('/src' not in p for p in sys.path)); import numpy, pyarrow, starlette"], cwd=cwd, env=env, capture_output=True,
                           text=True, check=True).stdout.split()
    assert Path(where[0]).is_relative_to(venv) and where[1] == "True"

    listed = gc("sensors", "list")
    assert listed.returncode == 0, listed.stderr
    names = {line.split()[0] for line in listed.stdout.splitlines() if line.strip()}
    assert names == {"scc1300-d02", "aist-350", "hg1700", "adis16405", "stim300", "adis16495", "bmi160"}

    pred = gc("predict", "--latitude", "61.449")
    assert pred.returncode == 0, pred.stderr
    table = [line.split() for line in pred.stdout.splitlines() if line.split() and line.split()[0][0].isdigit()]
    assert table[-1][1] == "3.583", pred.stdout  # the 2-sigma at 8 h, the README's figure for the paper's setup

    plan = gc("plan", "--latitude", "61.449", "--target-two-sigma", "10", "--budget", "3h", "--json")
    assert plan.returncode == 0, plan.stderr
    assert json.loads(plan.stdout)["white_limit_s"] == pytest.approx(3293, rel=0.01)  # 0.915 h

    rec = cwd / "rec.parquet"
    sim = gc("simulate", "--sensor", "adis16495", "--latitude", "45", "--duration", "10min", "--out", str(rec))
    assert sim.returncode == 0 and rec.exists(), sim.stderr
    allan = gc("allan", str(rec), "--json")
    assert allan.returncode == 0, allan.stderr
    # the preset's angle random walk (0.09 deg/sqrt(h)) read back from the simulated recording
    assert json.loads(allan.stdout)[0]["noise"]["arw_deg_rth"] == pytest.approx(0.09, rel=0.1)
    session = cwd / "seek"
    run = gc("run", "seek", "--rate", "20", "--duration", "30min", "--dwell", "2min", "--session", str(session), "--json")
    assert run.returncode == 0, run.stderr
    assert "heading_deg" in json.loads(run.stdout.strip().splitlines()[-1])
    rep = gc("report", str(session), "--out", str(cwd / "r.html"))
    assert rep.returncode == 0, rep.stderr
    assert "data:image/png;base64," in (cwd / "r.html").read_text()
    # the live view serves its page and the plotting library from the installed wheel alone
    view = subprocess.Popen([str(venv / "bin" / "gyrocompass"), "view", str(session), "--port", "0"], cwd=cwd, env=env,
                            stderr=subprocess.PIPE, text=True)
    try:
        line = view.stderr.readline()
        assert "http://127.0.0.1:" in line, line
        url = line.split(" at ")[1].split()[0]
        import time
        import urllib.request

        deadline = time.monotonic() + 120
        while True:
            try:
                page = urllib.request.urlopen(url, timeout=5).read().decode()
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.3)
        assert "uPlot.iife.min.js" in page
        lib = urllib.request.urlopen(url + "static/vendor/uPlot.iife.min.js", timeout=5).read()
        assert b"uPlot" in lib and len(lib) > 10_000
        snap = json.load(urllib.request.urlopen(url + "snapshot", timeout=10))
        assert snap["protocol"] == "seek" and snap["state"] == "completed"
    finally:
        view.terminate()
        view.wait(timeout=30)
