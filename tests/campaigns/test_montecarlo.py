"""``gyrocompass montecarlo`` as users run it: on the local pool, on a dask.distributed cluster
(in-process, and separately started scheduler and worker processes) with the same results to the
bit, through a worker killed and a campaign killed, and bad input in one line."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from gyrocompass.cli.main import main
from tamper import fed_pipe

BASE = ["montecarlo", "--protocol", "seek", "--duration", "4h", "--estimator", "paper-ekf,batch-gn", "--seed", "5"]


def _gc(*args, **kw):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen([sys.executable, "-m", "gyrocompass", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, **kw)


def _finals(d: Path):
    t = pq.read_table(sorted((d / "finals").glob("chunk-*.parquet"))).sort_by([("run", "ascending"), ("estimator", "ascending")])
    return t.to_pylist()


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    d = tmp_path_factory.mktemp("mc") / "ref"
    assert main(BASE + ["--runs", "60", "--chunk", "10", "--workers", "2", "--out", str(d), "--json"]) == 0
    return d


def test_the_summary_json_and_the_dataset(reference, capsys):
    assert main(BASE + ["--runs", "60", "--chunk", "10", "--workers", "2", "--out", str(reference), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)  # the finished campaign is read back, nothing run again
    assert doc["runs"] == 60 and set(doc["estimators"]) == {"paper-ekf", "batch-gn"}
    e = doc["estimators"]["batch-gn"]
    for key in ("final_abs_error_p95_deg", "final_two_sigma_median_deg", "coverage_two_sigma", "bias_deg"):
        assert isinstance(e[key], float)
    assert set(e["time_to_p95_below_threshold_s"]) == {"10", "5", "4", "2", "1"}
    rows = _finals(reference)
    assert len(rows) == 120 and sorted({r["run"] for r in rows}) == list(range(60))
    steps = pq.read_table(sorted((reference / "steps").glob("chunk-*.parquet")))
    assert set(steps.column_names) >= {"run", "estimator", "t_s", "estimate", "sd", "truth", "error"}


def test_results_do_not_depend_on_workers_or_chunks(reference, tmp_path):
    d = tmp_path / "one"
    assert main(BASE + ["--runs", "60", "--chunk", "7", "--workers", "1", "--out", str(d)]) == 0
    assert _finals(d) == _finals(reference)


@pytest.mark.slow
def test_an_in_process_dask_cluster_gives_the_same_results(reference):
    from distributed import Client, LocalCluster

    from gyrocompass.campaigns.runs import campaign, make_specs
    from gyrocompass.campaigns.results_dir import chunk_tables
    from gyrocompass.cli.configs import experiment_config, sim_rig_config

    rig = sim_rig_config("sim", sensor=None, rate_hz=None, latitude_deg=61.449, seed=0, heading_of_zero_deg=0.0)
    cfg = experiment_config("seek", rig, {"duration_s": 4 * 3600.0, "estimator": "paper-ekf"}, {})
    specs = make_specs("seek", cfg, rig, 60, root_seed=5, estimators=("batch-gn",))
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False, protocol="tcp://", host="127.0.0.1",
                      dashboard_address=None) as cluster, Client(cluster) as client:
        results = campaign(specs, client.get_executor(), chunk_size=10)
    got = chunk_tables(results)[1].sort_by([("run", "ascending"), ("estimator", "ascending")]).to_pylist()
    assert got == _finals(reference)


@pytest.fixture(scope="module")
def dask_cluster(tmp_path_factory):
    """A scheduler and two worker processes, started as a user would, on loopback: one cluster
    for the tests that use it (they share an xdist group, so one worker process runs both; the
    one that kills a worker leaves the nanny's replacement behind)."""
    sched_file = tmp_path_factory.mktemp("dask") / "scheduler.json"
    bin_dir = Path(sys.executable).parent
    sched = subprocess.Popen([str(bin_dir / "dask"), "scheduler", "--host", "127.0.0.1", "--port", "0",
                              "--no-dashboard", "--scheduler-file", str(sched_file)],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 60
    while time.time() < deadline and not sched_file.exists():
        time.sleep(0.1)
    address = json.loads(sched_file.read_text())["address"]
    worker = subprocess.Popen([str(bin_dir / "dask"), "worker", "--scheduler-file", str(sched_file), "--nworkers", "2",
                               "--nthreads", "1", "--no-dashboard", "--host", "127.0.0.1"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    from distributed import Client

    with Client(address, timeout="30s") as c:
        c.wait_for_workers(2, timeout=60)
    yield address, worker
    for p in (worker, sched):
        p.terminate()
        try:
            p.wait(timeout=30)
        except subprocess.TimeoutExpired:
            p.kill()


@pytest.mark.slow
@pytest.mark.xdist_group("dask")
def test_a_separately_started_cluster_gives_the_same_results(reference, dask_cluster, tmp_path):
    address, _ = dask_cluster
    d = tmp_path / "dask"
    proc = _gc(*BASE, "--runs", "60", "--chunk", "10", "--scheduler", address, "--out", str(d))
    out, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err
    assert _finals(d) == _finals(reference)


@pytest.mark.slow
@pytest.mark.xdist_group("dask")
def test_a_worker_killed_mid_campaign_loses_no_run(reference, dask_cluster, tmp_path):
    import psutil

    address, worker = dask_cluster
    d = tmp_path / "killed"
    proc = _gc(*BASE, "--runs", "60", "--chunk", "5", "--scheduler", address, "--out", str(d))
    deadline = time.time() + 120
    while time.time() < deadline and len(list((d / "finals").glob("chunk-*.parquet"))) < 2:
        time.sleep(0.05)
    children = psutil.Process(worker.pid).children(recursive=True)
    victims = [c for c in children if "python" in c.name().lower() or "dask" in " ".join(c.cmdline())]
    assert victims
    victims[-1].kill()  # one worker process dies; its nanny starts another, the scheduler reruns its task
    out, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err
    assert _finals(d) == _finals(reference)  # every run once, and the same


@pytest.mark.slow
def test_a_killed_campaign_resumes_and_skips_finished_runs(reference, tmp_path):
    d = tmp_path / "resumed"
    proc = _gc(*BASE, "--runs", "60", "--chunk", "5", "--workers", "2", "--out", str(d))
    deadline = time.time() + 120
    while time.time() < deadline and len(list((d / "finals").glob("chunk-*.parquet"))) < 3:
        time.sleep(0.02)
    import psutil

    workers = psutil.Process(proc.pid).children(recursive=True)
    assert workers
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done_before = {p.name: p.stat().st_mtime_ns for p in (d / "finals").glob("chunk-*.parquet")}
    assert 0 < len(done_before) < 12
    # the killed campaign's workers notice their parent is gone and end: none is left waiting
    _, alive = psutil.wait_procs(workers, timeout=20)
    assert not alive, [p.pid for p in alive]
    assert main(BASE + ["--runs", "60", "--chunk", "5", "--workers", "2", "--out", str(d)]) == 0
    after = {p.name: p.stat().st_mtime_ns for p in (d / "finals").glob("chunk-*.parquet")}
    assert all(after[k] == v for k, v in done_before.items())  # finished chunks were not run again
    assert _finals(d) == _finals(reference)


@pytest.mark.slow
def test_a_terminated_campaign_says_so_keeps_its_chunks_and_resumes(reference, tmp_path):
    # SIGTERM (a scheduler's stop, a closed terminal's SIGHUP) as Ctrl-C: one line, 128 + 15
    d = tmp_path / "terminated"
    args = [*BASE, "--runs", "200", "--chunk", "5", "--workers", "2", "--out", str(d)]  # seconds of work
    proc = _gc(*args)
    deadline = time.time() + 120
    while time.time() < deadline and len(list((d / "finals").glob("chunk-*.parquet"))) < 2:
        time.sleep(0.02)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert err.strip().splitlines()[-1] == "gyrocompass: stopped by signal 15" and "Traceback" not in err
    kept = len(list((d / "finals").glob("chunk-*.parquet")))
    assert 2 <= kept < 40
    # the same command again finishes it: every run once
    head = _finals(reference)[:20]  # runs 0-9 of the reference, run as the first chunks here too
    assert main(args) == 0
    rows = _finals(d)
    assert len(rows) == 400 and sorted({r["run"] for r in rows}) == list(range(200))
    assert rows[:20] == head


def _stop_signal_dispositions_in_a_run():
    """What SIGINT, SIGQUIT, SIGTERM and SIGHUP do inside a run in this process, as names."""
    from gyrocompass.sessions.signals import stop_signals_as_interrupts

    with stop_signals_as_interrupts():
        return [getattr(signal.getsignal(s), "name", "handler")
                for s in (signal.SIGINT, signal.SIGQUIT, signal.SIGTERM, signal.SIGHUP)]


def test_a_pool_worker_leaves_stop_signals_to_the_campaigns_driver():
    # the cause of the hang below, without the race: a run inside a worker installed the run's
    # raising handlers again, so the pool's SIGTERM to a worker stuck in a write was raised there
    from concurrent.futures import ProcessPoolExecutor

    from gyrocompass.campaigns.runs import warm_worker

    with ProcessPoolExecutor(max_workers=1, initializer=warm_worker) as ex:
        assert ex.submit(_stop_signal_dispositions_in_a_run).result(timeout=120) == ["SIG_IGN", "SIG_IGN", "SIG_DFL", "SIG_DFL"]


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_stop_signal_to_the_campaigns_whole_process_group_ends_it(signum, tmp_path):
    # a terminal's Ctrl-C, `timeout`, `kill -TERM -PGID` and a service manager's stop signal every
    # process of the group, the workers too: the campaign still ends at once, in one line, with its
    # finished chunks kept and no worker left (on SIGTERM it hung for good: a worker killed by the
    # signal broke the pool, and the other, blocked writing its result, took the pool's SIGTERM for
    # the campaign's own stop and wrote that exception into the same full pipe)
    import psutil

    d = tmp_path / "group"
    args = [*BASE, "--runs", "1000", "--chunk", "5", "--workers", "2", "--out", str(d)]  # 200 chunks, 20 s or more
    proc = _gc(*args, start_new_session=True)
    deadline = time.time() + 120
    while time.time() < deadline and len(list((d / "finals").glob("chunk-*.parquet"))) < 2:
        time.sleep(0.02)
    workers = psutil.Process(proc.pid).children(recursive=True)
    assert workers
    os.killpg(proc.pid, signum)
    try:
        _, err = proc.communicate(timeout=60)  # at most a chunk's work (a second or two) and the exit
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail("the campaign did not end within 60 s of the stop signal")
    assert proc.returncode == 128 + signum, err
    last = "gyrocompass: interrupted" if signum == signal.SIGINT else f"gyrocompass: stopped by signal {int(signum)}"
    assert err.strip().splitlines()[-1] == last and "Traceback" not in err, err
    assert 2 <= len(list((d / "finals").glob("chunk-*.parquet"))) < 200
    _, alive = psutil.wait_procs(workers, timeout=20)
    assert not alive, [p.pid for p in alive]


@pytest.mark.parametrize("args,match", [
    (["--runs", "0"], "not in the range"),
    (["--runs", "-5"], "not in the range"),
    (["--runs", "10", "--estimator", "paper-ekf,oracle"], "unknown oracle"),
    (["--runs", "10", "--initial-offset", "sideways"], "give degrees or 'random'"),
    (["--runs", "10", "--latitude", "90"], "pole"),
    (["--runs", "10", "--workers", "2", "--scheduler", "tcp://127.0.0.1:9"], "give one"),
    (["--runs", "10", "--plot", "x.pdf"], "give a .png name"),
    # a malformed address is refused at once (it waited out 20 s, then printed a traceback)
    (["--runs", "10", "--scheduler", "garbage://x"], "scheme 'garbage' is not one of dask's"),
    (["--runs", "10", "--scheduler", "tcp://"], "not HOST:PORT"),
    (["--runs", "10", "--scheduler", "notaurl"], "not HOST:PORT"),
    (["--runs", "10", "--scheduler", "tcp://host:port"], "not HOST:PORT"),
    (["--runs", "2", "--duration", "1e9h"], "longer than a year"),  # it ran on (a hang)
])
def test_bad_input_is_one_line(tmp_path, capsys, args, match):
    t0 = time.monotonic()
    assert main(["montecarlo", *args, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and match in err, err
    assert time.monotonic() - t0 < 10 and not (tmp_path / "o").exists()  # at once, and nothing left behind


@pytest.mark.slow  # real-time: waits on the emulated devices or a timeout
def test_an_unreachable_scheduler_is_reported_in_time(tmp_path, capsys):
    t0 = time.time()
    assert main(["montecarlo", "--runs", "10", "--scheduler", "tcp://127.0.0.1:9", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert time.time() - t0 < 30 and len(err.splitlines()) == 1 and "no scheduler answered" in err, err
    assert not (tmp_path / "o").exists()  # a failed campaign leaves no results directory behind


def test_a_damaged_or_foreign_chunk_is_set_aside_and_computed_again(reference, tmp_path, capsys):
    """A chunk copied over another (it holds other runs: the summary said 35 runs for 40) and a
    truncated one (an internal error): both are set aside, named, and computed again."""
    import shutil

    d = tmp_path / "c"
    shutil.copytree(reference, d)
    finals = d / "finals"
    shutil.copy(finals / "chunk-000001.parquet", finals / "chunk-000002.parquet")
    data = (d / "steps" / "chunk-000003.parquet").read_bytes()
    (d / "steps" / "chunk-000003.parquet").write_bytes(data[: len(data) // 2])
    assert main(BASE + ["--runs", "60", "--chunk", "10", "--workers", "2", "--out", str(d), "--json"]) == 0
    cap = capsys.readouterr()
    assert json.loads(cap.out)["runs"] == 60
    assert "chunk 2 holds runs 10..19, not 20..29: set aside" in cap.err and "chunk 3 cannot be read" in cap.err
    assert (finals / "chunk-000002.parquet.damaged").exists()
    assert _finals(d) == _finals(reference)


def test_a_directory_holding_another_campaign_is_refused(reference, capsys):
    assert main(BASE[:-2] + ["--seed", "6", "--runs", "60", "--chunk", "10", "--out", str(reference)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "holds another campaign" in err and "seed" in err, err


def test_a_definition_that_is_a_pipe_is_one_line(tmp_path, capsys):
    """A named pipe as campaign.json was read, and waited on, for ever."""
    out = tmp_path / "camp"
    out.mkdir()
    with fed_pipe(out / "campaign.json", b"{}"):
        assert main(BASE[:-2] + ["--runs", "4", "--chunk", "2", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "campaign.json: is not a regular file" in err, err
    assert sorted(p.name for p in out.iterdir()) == ["campaign.json"]
