"""The campaign driver holds a bounded number of chunks: it takes the specs as the chunks go out,
and lets each chunk's results go once handed on."""

from concurrent.futures import ThreadPoolExecutor

import numpy as np

from gyrocompass.campaigns.runs import campaign, iter_specs, make_specs
from gyrocompass.devices.sim.sim_rig import SimRigConfig
from gyrocompass.devices.sim.world import Truth
from gyrocompass.experiments.seek import SeekConfig
from gyrocompass.io.sensor_files import load_sensor


def test_specs_are_drawn_as_the_chunks_go_out_and_the_order_holds():
    drawn = []

    def specs():
        for i in range(1000):
            drawn.append(i)
            yield i

    seen = []

    def on_chunk(k, result):
        # never more specs drawn than the chunks handed on so far and the four in flight hold
        # (chunks may finish out of order: counted by how many were handed on, not by number)
        assert len(drawn) <= (len(seen) + 4) * 10, (k, len(seen), len(drawn))
        seen.append((k, result))

    with ThreadPoolExecutor(max_workers=2) as ex:
        assert campaign(specs(), ex, chunk_size=10, on_chunk=on_chunk, task=sum, in_flight=4) == []
    assert sorted(seen) == [(k, sum(range(10 * k, 10 * k + 10))) for k in range(100)]
    # without a callback, every result in the specs' order; skipped chunks left out
    with ThreadPoolExecutor(max_workers=2) as ex:
        got = campaign(range(95), ex, chunk_size=10, task=len, skip=lambda k: k == 3, in_flight=2)
    assert got == [10] * 8 + [5]


def test_each_run_seed_is_the_child_spawn_gives():
    spec = load_sensor("scc1300-d02")
    cfg = SeekConfig(latitude_deg=61.449, sensor=spec)
    rig = SimRigConfig(sensor=spec, truth=Truth(61.449, 0.0))
    seeds = [s.rig.seed for s in iter_specs("seek", cfg, rig, 5, root_seed=9)]
    children = np.random.SeedSequence(9).spawn(5)
    assert seeds == [int(c.spawn(2)[0].generate_state(1, dtype=np.uint64)[0]) for c in children]
    assert [s.rig.seed for s in make_specs("seek", cfg, rig, 5, root_seed=9)] == seeds
