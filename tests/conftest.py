"""Shared fixtures: built-in models, a CLI runner (in-process, or the installed script)."""

from __future__ import annotations

import os
import subprocess
import sysconfig
from dataclasses import dataclass
from pathlib import Path

import pytest

from usdgaze.cli import main
from usdgaze.model.builtin import load_builtin

SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


@dataclass
class Result:
    code: int
    out: str
    err: str


def installed_script() -> str:
    script = Path(sysconfig.get_path("scripts")) / "usdgaze"
    if not script.exists():
        pytest.fail(f"the usdgaze console script is not installed at {script}")
    return str(script)


# Command-line tests run in-process: the script adds only a process start to the same code,
# and tests/test_script.py runs every command once as a real process (decision 015).
# USDGAZE_CLI_MODES=in-process,script runs every command-line test both ways again.
CLI_MODES = [m for m in os.environ.get("USDGAZE_CLI_MODES", "in-process").split(",") if m]


@pytest.fixture(params=CLI_MODES)
def run_usdgaze(request, capsys):
    """Run ``usdgaze ARGS`` in-process (or, if USDGAZE_CLI_MODES asks, through the script)."""
    if request.param not in ("in-process", "script"):
        pytest.fail(f"USDGAZE_CLI_MODES: unknown mode {request.param!r} "
                    "(expected in-process, script)")

    def run(*args: str, cwd: Path | None = None) -> Result:
        args = [str(a) for a in args]
        if request.param == "in-process":
            old = os.getcwd()
            try:
                if cwd is not None:
                    os.chdir(cwd)
                code = main(args)
            finally:
                os.chdir(old)
            captured = capsys.readouterr()
            return Result(code, captured.out, captured.err)
        proc = subprocess.run([installed_script(), *args], capture_output=True, text=True,
                              cwd=cwd, timeout=300)
        return Result(proc.returncode, proc.stdout, proc.stderr)

    run.mode = request.param
    return run


@pytest.fixture
def the_sad_model():
    return load_builtin("sad")


@pytest.fixture
def the_happy_model():
    return load_builtin("happy")


def pytest_report_header(config):
    import numpy
    from pxr import Usd

    return f"usd-core {'.'.join(map(str, Usd.GetVersion()))}, numpy {numpy.__version__}"
