"""Results against the truth: only a simulation knows it, and only an analysis compares."""

from __future__ import annotations

from typing import Any

from gyrocompass.core.conventions import wrap_deg_180


def score(result: dict[str, Any], true_heading_deg: float | None) -> dict[str, Any]:
    """``result`` with the true heading of the stage zero (deg) and the error added, when the
    truth is known (a simulated rig's) and the result has a heading; otherwise unchanged."""
    if true_heading_deg is None or result.get("heading_deg") is None:
        return result
    return {**result, "true_heading_deg": true_heading_deg,
            "error_deg": float(wrap_deg_180(result["heading_deg"] - true_heading_deg))}
