"""``gyrocompass montecarlo``: thousands of simulated runs of an experiment, locally or on a Dask cluster."""

from __future__ import annotations

import gc
import json
import math
import os
from typing import Any

import click

from gyrocompass.cli.params import carousel_options, ExperimentName, check_latitude, parse_duration_s
from gyrocompass.core.errors import InputError

#: How long a scheduler may take to answer before it counts as unreachable, s.
SCHEDULER_TIMEOUT_S = 10.0


#: the schemes of dask.distributed's addresses
SCHEDULER_SCHEMES = ("tcp", "tls", "ws", "wss", "ucx", "inproc")


def check_scheduler_address(address: str) -> str:
    """A scheduler address that can be reached at all: ``tcp://HOST:PORT`` (or another of
    :data:`SCHEDULER_SCHEMES`; ``HOST:PORT`` means tcp).  Refused at once, one line, where it
    cannot: before, a malformed address waited out the connection timeout and then printed a
    traceback."""
    from urllib.parse import urlsplit

    text = address.strip()
    url = urlsplit(text if "://" in text else "tcp://" + text)
    if url.scheme not in SCHEDULER_SCHEMES:
        raise InputError(f"--scheduler {address}: the scheme {url.scheme!r} is not one of dask's "
                         f"({', '.join(SCHEDULER_SCHEMES)}); give e.g. tcp://127.0.0.1:8786")
    if url.scheme == "inproc":
        return text
    try:
        port = url.port
    except ValueError:
        port = None
    if not url.hostname or port is None:
        raise InputError(f"--scheduler {address}: not HOST:PORT; give e.g. tcp://127.0.0.1:8786")
    return text


def _executor(workers: int | None, scheduler: str | None):
    """A process pool on this machine, or the executor of a dask.distributed client (its address
    checked by :func:`check_scheduler_address`)."""
    if scheduler is not None:
        from distributed import Client

        try:
            client = Client(scheduler, timeout=f"{SCHEDULER_TIMEOUT_S:g}s", set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise InputError(f"--scheduler {scheduler}: no scheduler answered within {SCHEDULER_TIMEOUT_S:g} s "
                             f"({reason[:120]})") from None
        from gyrocompass.campaigns.runs import warm_worker

        # the compiled kernels loaded once on every worker there is, as a task of each (client.run
        # would load them on the worker's event loop, which then stops answering for seconds)
        warm = [client.submit(warm_worker, workers=[w], allow_other_workers=False, pure=False)
                for w in client.scheduler_info().get("workers", {})]
        if warm:
            client.gather(warm)
        return client.get_executor(), client.close
    from concurrent.futures import ProcessPoolExecutor

    from gyrocompass.campaigns.runs import warm_worker

    # the objects made so far out of the collector's sight: a forked worker's collections then do
    # not touch, and so copy, every page it shares with this process (its start-up 0.29-0.30 s
    # instead of 0.33-0.37; 1000 runs 1.27-1.57 s instead of 1.34-1.64, alternated)
    gc.freeze()
    pool = ProcessPoolExecutor(max_workers=workers or os.cpu_count() or 1, initializer=warm_worker,
                               initargs=(os.getpid(),))
    return pool, lambda: pool.shutdown(cancel_futures=True)


@click.command()
@click.option("--runs", type=click.IntRange(min=1), required=True, help="Number of simulated runs.")
@click.option("--protocol", type=ExperimentName(scored=True), default="seek", show_default=True,
              help="The experiment: any whose result can be scored against the simulation's truth.")
@click.option("--estimator", "estimators", default=None,
              help="Seek: estimators to score on the same runs, comma separated; the first one runs live (default best).")
@click.option("--rig", "rig_file", default="sim", show_default=True,
              help="'sim' or a simulated rig's file: its [truth] tilt, [stage] errors and [environment] for every run.")
@click.option("--sensor", default=None, help="The simulated gyro: preset or sensor TOML file (default: the rig's, scc1300-d02).")
@click.option("--filter-sensor", default=None, help="Tune the estimators with this sensor file instead (a mis-known gyro).")
@click.option("--latitude", "latitude_deg", type=float, default=None, help="Latitude, deg (default 61.449, or the plan's).")
@click.option("--duration", default=None, help="Length of each run (default: seek 8h, earth-rate 16h).")
@click.option("--dwell", default=None, help="Dwell per position (default 5min).")
@click.option("--settle", default=None, help="Discarded after every move (default 10s).")
@click.option("--start-dwell", "start_dwell", default=None, help="Seek: the dwell of the pairs the estimator places itself to settle the quadrant (best's quarter-turn start), e.g. 40s (default: --dwell).")
@click.option("--plan", "plan_path", default=None, type=click.Path(dir_okay=False),
              help="Measure a plan ('gyrocompass plan --out'): its dwell and settle, for its planned time to the target.")
@click.option("--initial-offset", default=None,
              help="Seek: the stage zero's true offset from east, deg, or 'random' (uniform over 360 deg; for indexing and carousel too); default 90.")
@click.option("--prior", type=click.Choice(["stated", "sweep"]), default=None, help="Seek: the prior (default stated).")
@click.option("--target-two-sigma", "target_two_sigma_deg", type=float, default=None,
              help="Seek: each run stops once its reported 2-sigma is down to this, deg.")
@click.option("--rate", "rate_hz", type=float, default=None, help="Gyro sample rate, Hz (default: the sensor's); below twice the sensor's bandwidth the bandwidth is lowered to the new Nyquist frequency, with a warning.")
@carousel_options
@click.option("--tilt-compensation/--no-tilt-compensation", default=True, show_default=True,
              help="Remove what the rig file's stage tilt adds to each dwell, from the simulated accelerometer.")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Root seed of the campaign.")
@click.option("--workers", type=click.IntRange(min=1), default=None, help="Local worker processes (default: one per core).")
@click.option("--scheduler", default=None, help="Address of a running dask.distributed scheduler (tcp://HOST:PORT).")
@click.option("--full-rate", is_flag=True, help="Simulate every sample instead of the dwell means (slower, same statistics).")
@click.option("--exact", is_flag=True,
              help="Run every run through the live experiment's own objects, one at a time, instead of the batched "
                   "engine (the seek with best: the same runs for the same seeds, many times faster).")
@click.option("--chunk", "chunk_size", type=click.IntRange(min=1), default=None,
              help="Runs per task (default: a quarter of the runs, 50 to 1000, on the batched engine; 50 one run at a time).")
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False), help="Results directory (resumable).")
@click.option("--plot", "plot_path", default=None, type=click.Path(dir_okay=False), help="Write the figure (PNG).")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as one JSON object.")
@click.option("--view", "with_view", is_flag=True, help="Serve the live view of the campaign as its runs finish.")
@click.option("--port", "view_port", type=int, default=8765, show_default=True, help="--view: TCP port (0: any free one).")
@click.option("--host", "view_host", default="127.0.0.1", show_default=True, help="--view: address to listen on.")
def montecarlo(runs, protocol, estimators, rig_file, sensor, filter_sensor, latitude_deg, duration, dwell, settle, start_dwell,
               plan_path,
               initial_offset,
               prior, target_two_sigma_deg, rate_hz, turn_rate_deg_s, segment_deg, travel_deg, tilt_compensation, seed, workers, scheduler, full_rate, exact, chunk_size, out_dir, plot_path, as_json,
               with_view, view_port, view_host):
    """Simulate many runs and say how accurate, how honest and how fast each estimator is."""
    from gyrocompass import __version__
    from gyrocompass.campaigns.runs import campaign, iter_specs, spec_chunks
    from gyrocompass.campaigns.results_dir import CampaignDir, run_chunk_tables
    from gyrocompass.campaigns.summary import CampaignSummary
    from gyrocompass.cli.configs import experiment_config, sim_rig_config
    from gyrocompass.cli.params import check_finite_deg
    from gyrocompass.cli.progress import progress_bar
    from gyrocompass.core.estimation.estimator_registry import ESTIMATORS
    from gyrocompass.experiments.registry import experiment_class
    from gyrocompass.io.sensor_files import load_sensor

    kind = experiment_class(protocol)
    quantity = kind.quantity
    assert quantity is not None  # the --protocol choice holds only experiments with one

    if not with_view and (view_port != 8765 or view_host != "127.0.0.1"):
        raise InputError("--port and --host are the live view's: give --view too")
    planned: dict[str, Any] = {}
    if plan_path is not None:
        from gyrocompass.cli.configs import plan_flags

        planned = plan_flags(plan_path, protocol, {"--dwell": dwell, "--settle": settle, "--duration": duration},
                             at_planned_time=True)
        dwell, settle, duration = planned["dwell"], planned["settle"], planned["duration"]
        latitude_deg = planned["latitude_deg"] if latitude_deg is None else latitude_deg
    latitude_deg = 61.449 if latitude_deg is None else latitude_deg
    if "dwell_s" not in kind.config_type.unused:
        dwell = dwell or "5min"

    if workers is not None and scheduler is not None:
        raise InputError("--workers and --scheduler both say where to run; give one")
    if scheduler is not None:
        scheduler = check_scheduler_address(scheduler)
    if plot_path is not None and not plot_path.lower().endswith(".png"):
        raise InputError(f"--plot {plot_path}: the figure is PNG; give a .png name")
    check_latitude(latitude_deg)
    if estimators is not None and not kind.scores_estimators:
        raise InputError(f"--estimator does not apply to {protocol}: it has its own estimation; leave it out")
    names = [n.strip() for n in (estimators or "best").split(",") if n.strip()] if kind.scores_estimators else []
    unknown = [n for n in names if n not in ESTIMATORS]
    if kind.scores_estimators and (not names or unknown):
        raise InputError(f"--estimator {estimators!r}: {'unknown ' + ', '.join(unknown) if unknown else 'none given'}; "
                         f"use {', '.join(ESTIMATORS)}")
    angle = kind.quantity is not None and kind.quantity.is_angle
    if initial_offset is not None and not kind.truth_from_east and not (
            angle and initial_offset.strip().lower() == "random"):
        raise InputError(f"--initial-offset does not apply to {protocol}; its runs keep the rig's true heading"
                         + (" (or 'random': a uniform true heading each run)" if angle else ""))
    initial_offset = "90" if initial_offset is None else initial_offset
    if initial_offset.strip().lower() == "random":
        offset = None
    else:
        try:
            offset = float(initial_offset)
        except ValueError:
            raise InputError(f"--initial-offset {initial_offset!r}: give degrees or 'random'") from None
        check_finite_deg(offset, "--initial-offset")
    rig = sim_rig_config(rig_file, sensor=sensor, rate_hz=rate_hz, latitude_deg=latitude_deg, seed=0,
                         heading_of_zero_deg=0.0)
    duration_s = parse_duration_s(duration) if duration else kind.default_duration_s
    values: dict[str, Any] = {"dwell_s": None if dwell is None else parse_duration_s(dwell, "--dwell"),
                              "settle_s": None if settle is None else parse_duration_s(settle, "--settle", allow_zero=True),
                              "duration_s": duration_s,
                              "tilt_compensation": tilt_compensation}
    values.update(prior=prior, target_two_sigma_deg=target_two_sigma_deg, turn_rate_deg_s=turn_rate_deg_s,
                  segment_deg=segment_deg, travel_deg=travel_deg,
                  start_dwell_s=None if start_dwell is None else parse_duration_s(start_dwell, "--start-dwell"))
    for key in ("positions", "turn_rate_deg_s"):
        if planned.get(key) is not None:
            values[key] = planned[key]
    if kind.scores_estimators:
        values["estimator"] = names[0]
    if kind.needs_known_heading:
        values["known_heading_deg"] = rig.truth.heading_of_zero_deg
    if filter_sensor is not None:
        spec = load_sensor(filter_sensor)
        values["sensor"] = spec.at_rate(rig.sensor.sample_rate_hz)
    config = experiment_config(protocol, rig, values, {"duration_s": f"{duration_s:g} s"})
    from gyrocompass.campaigns.batched import chunk_runs, run_chunk_batched, unsupported

    first = next(iter_specs(protocol, config, rig, 1, root_seed=seed, estimators=names[1:], initial_offset_deg=offset,
                            full_rate=full_rate))
    why_not = "--exact" if exact else unsupported([first])
    batched = why_not is None
    chunk_size = chunk_size or (chunk_runs(runs) if batched else 50)
    definition = {"gyrocompass": __version__, "runs": runs, "protocol": protocol, "estimators": names,
                  "config": config.as_dict(), "rig": rig.as_dict(), "initial_offset_deg": offset, "seed": seed,
                  "full_rate": bool(full_rate), "chunk": chunk_size, "engine": "batched" if batched else "per-run"}
    # where to run first: a scheduler that does not answer leaves no results directory behind
    executor, close = _executor(workers, scheduler)
    try:
        store = CampaignDir(out_dir)
        store.open(definition)

        def chunks():  # each a range of runs, its specs made where it runs: a million runs' are never all held
            return spec_chunks(protocol, config, rig, runs, chunk_size, root_seed=seed, estimators=names[1:],
                               initial_offset_deg=offset, full_rate=full_rate)

        for note in store.check_chunks():
            click.echo(f"gyrocompass: warning: --out {out_dir}: {note}", err=True)
        finished = store.finished_chunks()
    except BaseException:
        close()
        raise
    total = math.ceil(runs / chunk_size)
    viewer = None
    if with_view:
        from gyrocompass.cli.view_cmd import start_view

        try:
            viewer = start_view(out_dir, view_host, view_port, campaign=True)
        except BaseException:
            close()
            raise
    completed = False
    acc = CampaignSummary(protocol, quantity, names)
    merge = store.merge_in_order(acc, total)  # in chunk order, whatever the order they finish in
    compute_s = [0.0]  # the chunks' own seconds where they ran (this command's chunks)
    from gyrocompass.sessions.signals import stop_signals_as_interrupts

    try:
        # SIGTERM, SIGHUP and SIGQUIT stop it as Ctrl-C does: the finished chunks are kept, one
        # line says so, exit 128 + the signal (a rerun of the same command resumes)
        with stop_signals_as_interrupts(), progress_bar(runs, "montecarlo", unit="run", enabled=True) as tick:
            tick(sum(min(chunk_size, runs - k * chunk_size) for k in finished if k < total))

            def stored(k: int, chunk) -> None:
                # written, its summary added, and let go: the driver holds no run's rows
                store.write_chunk(k, (chunk.steps, chunk.finals))
                merge(k, chunk.summary)
                compute_s[0] += chunk.seconds
                tick(chunk.runs)

            for attempt in range(3):  # a worker that dies loses only its unfinished chunk: run the rest again
                done_before = store.finished_chunks()
                try:
                    campaign(None, executor, chunks=chunks(), on_chunk=stored,
                             task=run_chunk_batched if batched else run_chunk_tables,
                             skip=done_before.__contains__)
                    break
                except Exception as exc:
                    from concurrent.futures.process import BrokenProcessPool

                    if not isinstance(exc, BrokenProcessPool) or attempt == 2:
                        raise
                    close()
                    executor, close = _executor(workers, None)
        completed = True
    finally:
        close()
        if viewer is not None:
            from gyrocompass.cli.view_cmd import stop_view

            stop_view(viewer, graceful=completed)
    merge(-1, None)  # the rest, in order
    summary = acc.result()
    if plot_path:
        from gyrocompass.core.estimation.noise_model import NoiseModel
        from gyrocompass.core.estimation.prediction import predict_accuracy
        from gyrocompass.plots.campaign_plot import plot_campaign

        crb = None
        if kind.prediction_schedule is not None and quantity.is_angle:  # the bound on a heading
            pred = predict_accuracy(NoiseModel(rig.sensor), latitude_deg=latitude_deg, schedule=kind.prediction_schedule,
                                    protocol=protocol, dwell_s=config.dwell_s, dead_time_s=20.0, duration_s=duration_s)
            crb = (pred.times_s, pred.cramer_rao_two_sigma_deg)
        plot_campaign(summary, plot_path, crb=crb, title=f"{rig.sensor.name}, {protocol}, {runs} runs, {latitude_deg:g} deg")
    if as_json:
        brief = {"runs": summary["runs"], "engine": "batched" if batched else "per-run", "compute_s": compute_s[0],
                 "estimators": {n: {k: v for k, v in e.items() if k != "over_time"}
                                                         for n, e in summary["estimators"].items()}}
        click.echo(json.dumps(brief, allow_nan=False))
        return 0
    unit = quantity.key_unit
    engine = "on the batched engine" if batched else f"one run at a time ({why_not})"
    click.echo(f"{summary['runs']} runs of {protocol} ({rig.sensor.name}, {latitude_deg:g} deg, {duration_s / 3600:g} h), "
               f"{engine}; results in {out_dir}")
    for name, e in summary["estimators"].items():
        if not e["runs_with_estimate"]:
            click.echo(f"{name}: no run gave an estimate within {duration_s / 3600:g} h (each ended before its "
                       "estimation had the dwells it needs); give a longer --duration")
            continue
        lo, hi = e["coverage_two_sigma_interval_95"]
        click.echo(f"{name}: |error| p95 {e[f'final_abs_error_p95_{unit}']:.4g}, median 2-sigma "
                   f"{e[f'final_two_sigma_median_{unit}']:.4g}, bias {e[f'bias_{unit}']:+.3g}, coverage "
                   f"{100 * e['coverage_two_sigma']:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}], NEES {e['nees_mean']:.2f} "
                   f"(band {e['nees_band_95'][0]:.2f}-{e['nees_band_95'][1]:.2f})")
        if "time_to_p95_below_threshold_s" in e:
            times = ", ".join(f"{k} deg: {'never' if v is None else f'{v / 3600:.2f} h'}"
                              for k, v in e["time_to_p95_below_threshold_s"].items())
            click.echo(f"  95th percentile of |error| stays below {times}")
    return 0
