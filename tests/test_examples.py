"""The examples run as a user would run them, and say what they claim."""

import re
import subprocess
import sys
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def test_the_bridging_design_example_runs_and_meets_its_limit(tmp_path):
    path = EXAMPLES / "design_bridging.py"
    assert len(path.read_text().splitlines()) < 60
    done = subprocess.run([sys.executable, str(path), str(tmp_path)], capture_output=True,
                          text=True, timeout=300, check=True)
    out = done.stdout
    cycle = float(re.search(r"cycle (\d+\.\d+) s, saving", out).group(1))
    saving = float(re.search(r"saving (\d+\.\d+) %", out).group(1))
    assert cycle <= 1.45 and 5.0 < saving < 30.0
    own = float(re.search(r"own controller: cycle \d+\.\d+ s, saving (\d+\.\d+) %", out)
                .group(1))
    assert abs(own - saving) < 1.0  # the sampled controller reproduces the strategy
    assert (tmp_path / "trade_off.png").stat().st_size > 10_000
    assert (tmp_path / "compare.png").stat().st_size > 10_000
