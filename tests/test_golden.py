"""A golden layer: the writer's output must not change without anyone noticing.

An audit regenerates a delivered layer from its recorded inputs, so a change to sampling or
writing that alters old shots must be deliberate. When it is, regenerate the baseline with
``python tests/test_golden.py`` and say why in the commit.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

from usdgaze.cli import main

BASELINE = Path(__file__).parent / "baselines" / "golden_sh900_happy_seed3.usda"
ARGS = ["generate", "--emotion", "happy", "--seed", "3", "--frames", "1001-1024", "--fps", "24",
        "--shot", "sh900", "--character", "Golden", "--quiet", "-o"]
# Library versions are recorded in the layer; they are not what this baseline guards.
VERSIONS = re.compile(r'(string (?:numpyVersion|usdVersion|version) = )"[^"]*"')


def normalised(text: str) -> str:
    return VERSIONS.sub(r'\1"…"', text)


def test_the_writer_reproduces_the_golden_layer(tmp_path):
    out = tmp_path / "golden.usda"
    assert main([*ARGS, str(out)]) == 0
    assert normalised(out.read_text()) == normalised(BASELINE.read_text())


if __name__ == "__main__":
    sys.exit(main([*ARGS, str(BASELINE)]))
