"""No answer depends on what the process solved before (issue: one pipeline).

Two random transfers (seeded, in the reliability campaign's ranges) are solved as the
``crane-ocp transfer`` command solves them (global check on, grid sized for the move): each
alone in a fresh process through the command line, and again in this process through the API
after other transfers with other rope lengths, distances and limits have filled every memo.
Times and certificate figures must agree to 1e-12 s (they are bit-for-bit equal when every
reused build equals a fresh one). ``benchmarks/determinism.py`` runs the same comparison on 20
random transfers and the hard case of the reliability campaign.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from crane_ocp.memo import clear_memos
from crane_ocp.problems.transfer import TransferSpec, solve_transfer


def _cases(seed: int, n: int) -> list[TransferSpec]:
    rng = np.random.default_rng(seed)
    return [TransferSpec(float(rng.uniform(5.0, 40.0)), float(rng.uniform(3.0, 25.0)),
                         float(rng.uniform(0.8, 3.0)), float(rng.uniform(0.3, 1.5)))
            for _ in range(n)]


CASES = _cases(18, 2)
OTHERS = _cases(180, 2)


def _figures(result: dict) -> tuple:
    certificate = result["refined"]["certificate"]
    return (result["final_time_s"], result["certified"], certificate["terminal_error"],
            certificate["switching_residual"], certificate["sign_violation"])


def _api(spec: TransferSpec) -> tuple:
    result = solve_transfer(distance=spec.distance, rope_length=spec.rope_length,
                            max_speed=spec.max_speed, max_acceleration=spec.max_acceleration,
                            intervals=spec.sized_intervals(), baselines=False,
                            nonlinear=False, global_check=True)
    return _figures(json.loads(json.dumps(result.as_dict(), default=float)))


def _fresh_cli(spec: TransferSpec) -> tuple:
    done = subprocess.run(
        [sys.executable, "-m", "crane_ocp", "transfer", "--distance", repr(spec.distance),
         "--rope-length", repr(spec.rope_length), "--max-speed", repr(spec.max_speed),
         "--max-accel", repr(spec.max_acceleration), "--json", "--no-cache"],
        capture_output=True, text=True, timeout=600, check=False)
    assert done.returncode in (0, 1), done.stderr
    return _figures(json.loads(done.stdout))


@pytest.mark.slow
def test_fresh_process_and_after_other_solves_agree():
    fresh = [_fresh_cli(spec) for spec in CASES]
    clear_memos()
    for spec in OTHERS:  # fill every memo with other problems first
        _api(spec)
    warm = [_api(spec) for spec in CASES]
    for spec, alone, after in zip(CASES, fresh, warm, strict=True):
        assert abs(alone[0] - after[0]) <= 1e-12, (spec, alone, after)
        assert alone[1] == after[1], (spec, alone, after)
        np.testing.assert_allclose(after[2:], alone[2:], rtol=0, atol=1e-12)
