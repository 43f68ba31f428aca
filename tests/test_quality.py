"""The code's own checks, run as tests so that CI holds them: the type
checker on ``trlang/`` (the public API promises types: ``py.typed``) and the
linter on everything."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_the_type_checker_is_clean_on_trlang() -> None:
    from mypy import api  # (in the test extra)

    out, err, status = api.run(["--config-file", str(ROOT / "pyproject.toml")])
    assert status == 0, out + err
    assert "Success" in out


def test_the_linter_is_clean() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "ruff", "check", "--quiet", str(ROOT)],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert done.returncode == 0, done.stdout + done.stderr
