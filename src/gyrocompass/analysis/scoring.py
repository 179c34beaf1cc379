"""Results against the truth: only a simulation knows it, and only an analysis compares."""

from __future__ import annotations

from typing import Any

from gyrocompass.core.conventions import wrap_deg_180
from gyrocompass.devices.sim.world import Truth


def score(result: dict[str, Any], truth: Truth | None) -> dict[str, Any]:
    """``result`` with the true heading of the stage zero and the error added, when the truth is
    known and the result has a heading; otherwise unchanged."""
    if truth is None or result.get("heading_deg") is None:
        return result
    return {**result, "true_heading_deg": truth.heading_of_zero_deg,
            "error_deg": float(wrap_deg_180(result["heading_deg"] - truth.heading_of_zero_deg))}
