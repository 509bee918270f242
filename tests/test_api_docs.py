"""The API reference (``docs/api``, Sphinx autodoc + numpydoc) builds without a warning."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("sphinx", reason="the API reference needs sphinx (pip install '.[docs]')")
pytest.importorskip("numpydoc", reason="the API reference needs numpydoc")

DOCS = Path(__file__).resolve().parents[1] / "docs" / "api"


def test_api_reference_builds_without_warnings(tmp_path: Path) -> None:
    out, doctrees = tmp_path / "html", tmp_path / "doctrees"
    env = {**os.environ, "MPLBACKEND": "Agg"}
    completed = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "-q", "-b", "html", "-d", str(doctrees),
         str(DOCS), str(out)],
        capture_output=True, text=True, env=env, timeout=300, check=False,
    )
    assert completed.returncode == 0, completed.stdout + completed.stderr
    index = (out / "index.html").read_text()
    assert "crane_ocp API reference" in index
    page = (out / "modules" / "crane_ocp.problem.html").read_text()
    assert "MinimumTime" in page
