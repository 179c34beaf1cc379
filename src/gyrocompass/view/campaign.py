"""Following a Monte Carlo campaign's results directory as its chunks come in: the snapshot of
``montecarlo --view`` (and of ``gyrocompass view`` on a results directory).

Every refresh that finds new finished chunks reads those and adds them to the summary
(:class:`~gyrocompass.campaigns.summary.CampaignSummary`): per estimator, the median and the 95th
percentile of ``|error|`` and the median reported 2-sigma over time, filling in as runs finish,
and the coverage and consistency so far.  What the summary holds is a few numbers a run and a
fixed amount a step.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

from gyrocompass.campaigns.results_dir import DEFINITION, CampaignDir
from gyrocompass.campaigns.summary import CampaignSummary
from gyrocompass.core.errors import GyrocompassError, InputError
from gyrocompass.core.support.jsonable import json_safe
from gyrocompass.experiments.registry import experiment_class
from gyrocompass.io.input_files import check_small_file


def is_campaign_dir(directory: str | os.PathLike[str]) -> bool:
    """Whether the directory is a campaign's results directory (it has its definition)."""
    return (Path(directory) / DEFINITION).is_file()


class CampaignFollower:
    """The snapshot of one campaign's results directory, brought up to date by :meth:`refresh`."""

    def __init__(self, directory: str | os.PathLike[str]) -> None:
        self.dir = Path(directory)
        self.version = 0
        self.finished = False
        self.snapshot: dict[str, Any] = {"version": 0, "state": "waiting", "session": str(self.dir)}
        self._done: int | None = None
        self._acc: CampaignSummary | None = None
        self._summed: set[int] = set()

    def refresh(self) -> bool:
        """Read the chunks finished since the last call; True when the snapshot changed."""
        try:
            if (self.dir / DEFINITION).exists():  # (a pipe would be read for ever)
                check_small_file(self.dir / DEFINITION, str(self.dir / DEFINITION))
            definition = json.loads((self.dir / DEFINITION).read_text(encoding="utf-8"))
        except (OSError, ValueError, InputError) as exc:
            return self._set(-1, {"state": "waiting", "message": f"waiting for the campaign: {exc}"})
        store = CampaignDir(self.dir)
        chunks = store.finished_chunks()
        if len(chunks) == self._done:
            return False
        runs, size = int(definition["runs"]), int(definition["chunk"])
        total_chunks = math.ceil(runs / size)
        kind = experiment_class(str(definition["protocol"]))
        q = kind.quantity
        assert q is not None  # a campaign's protocol estimates a quantity
        summary: dict[str, Any] = {"runs": 0, "estimators": {}}
        if chunks:
            if self._acc is None:
                self._acc = CampaignSummary(kind.name, q, list(definition.get("estimators") or []))
            try:
                # only the chunks finished since the last look are read: the summary adds up
                store.summarize_into(self._acc, chunks - self._summed)
            except GyrocompassError as exc:
                return self._set(len(chunks), {"state": "damaged", "damage": str(exc)})
            self._summed |= chunks
            summary = self._acc.result()
        self.finished = len(chunks) >= total_chunks
        names = list(summary["estimators"])
        first = summary["estimators"][names[0]] if names else {}
        unit = q.key_unit
        return self._set(len(chunks), {
            "state": "completed" if self.finished else "running",
            "message": f"{summary['runs']} of {runs} runs" + (" (complete)" if self.finished else ""),
            "protocol": f"montecarlo {kind.name}", "sensor": definition["rig"]["sensor"]["name"],
            "latitude_deg": definition["rig"]["truth"]["latitude_deg"],
            "duration_s": definition["config"]["duration_s"], "elapsed_s": None, "remaining_s": None,
            "readout": {"label": f"95th percentile of the final |error|, {names[0] if names else ''}", "unit": q.unit,
                        "value": first.get(f"final_abs_error_p95_{unit}"), "two_sigma": None,
                        "note": (f"median reported 2-sigma {first[f'final_two_sigma_median_{unit}']:.3g} {q.unit}, coverage "
                                 f"{100 * first['coverage_two_sigma']:.1f} %") if first.get("coverage_two_sigma") is not None
                        else "", "final": self.finished},
            "counter_label": "runs", "n_estimates": summary["runs"], "runs_total": runs,
            "figures": [{"kind": "campaign", "caption": f"|error| of the {q.label} over the runs: median, 95th "
                         "percentile and the median reported 2-sigma, per estimator", "data": {
                             "unit": q.unit, "estimators": {n: {k: e["over_time"][k] for k in (
                                 "t_s", "abs_error_p50", "abs_error_p95", "two_sigma_median")} for n, e in
                                 summary["estimators"].items()}}}],
            "estimators": {n: {k: v for k, v in e.items() if k != "over_time"} for n, e in summary["estimators"].items()},
            "acquisition": None, "warning": None, "result": None, "complete": self.finished,
        })

    def _set(self, key: int, snapshot: dict[str, Any]) -> bool:
        self._done = key
        self.version += 1
        self.snapshot = json_safe({"version": self.version, "session": str(self.dir), **snapshot})
        return True
