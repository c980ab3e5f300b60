"""Every shell block of the README (and examples/README.md) runs as written, in order.

The blocks run in a fresh folder laid out like a clone (``examples/`` copied in, the shared
data beside it as ``../shared``), through bash, with the installed ``usdgaze`` script and
this Python first on the PATH. A plain block must exit 0. In a transcript block (lines
starting with ``$ ``) each command runs and the lines shown under it must appear in its
output, in order (``...`` stands for anything). The set-up block is what ``.ci/run`` runs.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

from tests.conftest import SHARED_DATA

ROOT = Path(__file__).resolve().parents[1]
BLOCK = re.compile(r"^```(?:sh|bash)\n(.*?)^```", re.S | re.M)


def shell_blocks(markdown: Path) -> list[str]:
    return BLOCK.findall(markdown.read_text(encoding="utf-8"))


def transcript(block: str) -> list[tuple[str, list[str]]]:
    """(command, expected output lines) of a ``$ `` block; continuation lines joined."""
    steps: list[tuple[str, list[str]]] = []
    for line in block.splitlines():
        if line.startswith("$ "):
            steps.append((line[2:], []))
        elif steps and line.strip():
            steps[-1][1].append(line)
    return steps


def _pattern(line: str) -> re.Pattern:
    parts = [re.escape(p) for p in re.split(r"\.\.\.|…", line.strip())]
    return re.compile(".*".join(parts))


def check_output(command: str, expected: list[str], output: str) -> None:
    lines = [ln.strip() for ln in output.splitlines()]
    at = 0
    for want in expected:
        pattern = _pattern(want)
        while at < len(lines) and not pattern.fullmatch(lines[at]):
            at += 1
        assert at < len(lines), f"`{command}` printed no line like {want!r}:\n{output}"
        at += 1


@pytest.fixture(scope="module")
def clone(tmp_path_factory):
    if not SHARED_DATA.is_dir():
        pytest.skip(f"the README's analysis examples read {SHARED_DATA}, which is absent")
    top = tmp_path_factory.mktemp("readme")
    repo = top / "repo"
    repo.mkdir()
    shutil.copytree(ROOT / "examples", repo / "examples")
    (top / "shared").symlink_to(SHARED_DATA.parent)
    return repo


def _env() -> dict[str, str]:
    env = dict(os.environ)
    bins = [sysconfig.get_path("scripts"), str(Path(sys.executable).parent)]
    env["PATH"] = os.pathsep.join([*bins, env.get("PATH", "")])
    env.pop("PXR_PLUGINPATH_NAME", None)
    return env


def run(command: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", "-c", command], cwd=cwd, env=_env(), capture_output=True,
                          text=True, timeout=600)


def run_block(block: str, cwd: Path) -> None:
    if any(line.startswith("$ ") for line in block.splitlines()):
        for command, expected in transcript(block):
            done = run(command, cwd)
            assert "Traceback" not in done.stderr, done.stderr
            check_output(command, expected, done.stdout + done.stderr)
    else:
        done = run("set -euo pipefail\n" + block, cwd)
        assert done.returncode == 0, f"this block failed:\n{block}\n{done.stdout}{done.stderr}"


def test_every_readme_shell_block_runs_as_written_in_order(clone):
    blocks = shell_blocks(ROOT / "README.md")
    setup, tour = blocks[0], blocks[1:]
    assert "pip install" in setup and "pytest" in setup  # .ci/run runs this one
    code = ["\n".join(ln.split("#", 1)[0] for ln in b.splitlines()) for b in tour]
    assert not any("pip install" in c or re.search(r"\bpytest\b", c) for c in code)
    for block in tour:
        run_block(block, clone)
    for block in shell_blocks(ROOT / "examples" / "README.md"):
        run_block(block, clone)


def test_no_readme_command_elides_its_arguments():
    for markdown in (ROOT / "README.md", ROOT / "examples" / "README.md"):
        for block in shell_blocks(markdown):
            for line in block.splitlines():
                command = line[2:] if line.startswith("$ ") else line
                if line.startswith("$ ") or not any(
                        ln.startswith("$ ") for ln in block.splitlines()):
                    code = command.split("#", 1)[0]
                    assert "..." not in code and "…" not in code, line


TOP = ("usdgaze", "schemas", "docs", "tests", "examples", "benchmarks", "farm_scripts", ".ci")


def test_every_file_the_readme_names_exists():
    """Links, and repository paths in backticks (``docs/figures/make_figures.py``)."""
    for markdown in (ROOT / "README.md", ROOT / "examples" / "README.md", ROOT / "docs" / "design.md",
                     ROOT / "docs" / "method.md"):
        text = markdown.read_text(encoding="utf-8")
        for target in re.findall(r"\]\(([^)#]+)\)", text):
            if "://" not in target:
                assert (markdown.parent / target).exists(), (markdown.name, target)
        for token in re.findall(r"`([^`\s]+)`", text):
            path = token.split("::")[0].rstrip(".,;:")
            if path.split("/")[0] in TOP and "/" in path and not any(c in path for c in "*{<"):
                assert (ROOT / path).exists(), (markdown.name, token)


def test_the_committed_example_assets_are_what_their_script_makes(tmp_path):
    done = subprocess.run([sys.executable, str(ROOT / "examples" / "make_examples.py"),
                           str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    for name in ("alice.usd", "kai.usda", "sh010.usda"):
        assert (tmp_path / name).read_bytes() == (ROOT / "examples" / name).read_bytes(), name
