"""The README's Python tour runs as written and prints what its comments claim."""

from __future__ import annotations

import contextlib
import io
import math
import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_python_blocks_run_and_print_their_claims():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert len(blocks) >= 2
    namespace: dict[str, object] = {}
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        for block in blocks:
            exec(compile(block, str(README), "exec"), namespace)  # noqa: S102
    lines = out.getvalue().splitlines()
    # Tour: T = 2 sqrt(D / a) = 4 s with the switch at 2 s, certified.
    assert lines[0].startswith("Solve_Succeeded") and " 4.0 (2.0,)" in lines[0]
    assert lines[1] == "True"
    # Minimum of T + 12 D^2 / T^3 (energy of the best move in time T) for D = 4 m.
    assert abs(float(lines[2]) - (36 * 4.0**2) ** 0.25) < 1e-8
    assert math.isfinite(float(lines[2]))
