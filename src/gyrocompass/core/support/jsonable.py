"""Plain JSON values from numerical results: numpy scalars and arrays become Python numbers and
lists, and non-finite floats become None (JSON has no NaN)."""

from __future__ import annotations

import base64
import math

import numpy as np


def json_safe(obj):
    """``obj`` with every dict, list, tuple and array walked and every number made JSON-safe."""
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, np.ndarray)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if math.isfinite(v) else None
    return obj


def encode_array(a) -> dict:
    """An array as a JSON value that :func:`decode_array` restores bit for bit (little-endian bytes
    in base64, with dtype and shape)."""
    arr = np.ascontiguousarray(a)
    if arr.dtype.kind not in "fiub":
        raise ValueError(f"arrays of dtype {arr.dtype} are not encoded")
    le = arr.astype(arr.dtype.newbyteorder("<"), copy=False)
    return {"dtype": le.dtype.str, "shape": list(arr.shape), "b64": base64.b64encode(le.tobytes()).decode("ascii")}


def decode_array(d) -> np.ndarray:
    """The array :func:`encode_array` wrote; ValueError for anything else."""
    try:
        dtype = np.dtype(d["dtype"])
        shape = tuple(int(s) for s in d["shape"])
        raw = base64.b64decode(d["b64"], validate=True)
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"not an encoded array ({exc})") from None
    if dtype.kind not in "fiub" or dtype.hasobject:
        raise ValueError(f"not an encoded array (dtype {dtype})")
    if len(raw) != dtype.itemsize * int(np.prod(shape, dtype=np.int64)):
        raise ValueError("not an encoded array (its size does not match its shape)")
    return np.frombuffer(raw, dtype=dtype).reshape(shape).astype(dtype.newbyteorder("="))


def generator_state(rng: np.random.Generator) -> dict:
    """A random generator's state as plain JSON values (PCG64: two big integers and two flags)."""
    state = rng.bit_generator.state
    if any(isinstance(v, np.ndarray) for v in state.values()):
        raise ValueError(f"{type(rng.bit_generator).__name__} states hold arrays; use PCG64")
    return {k: (dict(v) if isinstance(v, dict) else v) for k, v in state.items()}


def set_generator_state(rng: np.random.Generator, state: dict) -> None:
    """Restore :func:`generator_state`; ValueError when it is not this generator's kind."""
    if not isinstance(state, dict) or state.get("bit_generator") != type(rng.bit_generator).__name__:
        raise ValueError(f"a {type(rng.bit_generator).__name__} state was expected")
    try:
        rng.bit_generator.state = state
    except (TypeError, ValueError, KeyError, OverflowError) as exc:  # a crafted 2**400 overflows
        raise ValueError(f"malformed generator state ({exc})") from None
