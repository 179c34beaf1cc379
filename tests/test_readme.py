"""What the README shows a user runs as shown."""

import re
from pathlib import Path

import pytest

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()


@pytest.mark.slow
def test_the_python_example_runs_a_seek_and_gives_a_typed_result(capsys):
    block = re.search(r"### From Python.*?```python\n(.*?)```", README, re.S).group(1)
    assert len(block.strip().splitlines()) == 5
    namespace: dict = {}
    exec(compile(block, "README.md", "exec"), namespace)
    result = namespace["outcome"].typed
    assert type(result).__name__ == "SeekResult" and result.pairs > 40
    # the paper's setup: 2-sigma 3 to 5.5 deg after 8 h, and the truth (0 deg) inside it
    assert 3.0 < result.heading_two_sigma_deg < 5.5 and abs(result.heading_deg) < result.heading_two_sigma_deg
    printed = capsys.readouterr().out.split()
    assert float(printed[0]) == result.heading_deg
