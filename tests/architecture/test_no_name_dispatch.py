"""Nothing outside ``experiments/`` compares a protocol's name, and nothing outside ``devices/``
compares a rig kind: the layers ask the experiment's class and the rig registry instead."""

from __future__ import annotations

import ast
from pathlib import Path

from gyrocompass.devices.rig_kinds import RIG_KINDS
from gyrocompass.experiments.registry import EXPERIMENTS

PACKAGE = Path(__file__).resolve().parents[2] / "src" / "gyrocompass"


def _compared_strings(tree: ast.AST) -> list[tuple[int, str]]:
    """Every string constant an ``==``, ``!=``, ``in`` or ``not in`` compares with (tuples, lists
    and sets of them too), with its line."""
    out = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.Compare):
            continue
        for operand in [node.left, *node.comparators]:
            items = operand.elts if isinstance(operand, (ast.Tuple, ast.List, ast.Set)) else [operand]
            out += [(node.lineno, i.value) for i in items if isinstance(i, ast.Constant) and isinstance(i.value, str)]
    return out


def _offences(names: set[str], own: str) -> list[str]:
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE)
        if rel.parts[0] == own:
            continue
        for line, text in _compared_strings(ast.parse(path.read_text())):
            if text in names:
                found.append(f"{rel}:{line} compares {text!r}")
    return found


def test_the_check_sees_a_name_compared():
    # the checker itself: the forms the house used before (a name, a tuple of names, a kind)
    code = 'if data.name == "seek": pass\nif x in ("earth-rate", "characterize"): pass\nif kind != "hardware": pass'
    assert [t for _, t in _compared_strings(ast.parse(code))] == ["seek", "earth-rate", "characterize", "hardware"]


def test_no_protocol_name_is_compared_outside_the_experiments():
    assert not _offences(set(EXPERIMENTS), "experiments")


def test_no_rig_kind_is_compared_outside_the_devices():
    assert not _offences(set(RIG_KINDS), "devices")
