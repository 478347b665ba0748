"""The tutorials' commands, run as written and in order (docs/getting-started.md,
docs/own-data.md): every line of their ``bash`` blocks and every ``python`` block, in a
fresh folder, each exiting 0. Install lines (clone, venv, pip) are what .ci/run and a new
virtual environment do before the suite."""

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
INSTALL = ("git clone", "python3 -m venv", "pip install")
pytestmark = pytest.mark.long(70)


# Sections that need nothing from the page above them: run as tests of their own, so that
# the suite's workers share the page.
ON_THEIR_OWN = {"own-data.md": "## The field's benchmarks"}


def steps(text: str) -> list[tuple[str, str]]:
    """(language, text) of each command of a page's ``text``: a ``bash`` line (backslash
    continuations joined, comments dropped) or a whole ``python`` block, in page order."""
    out = []
    for lang, body in re.findall(r"```(\w*)\n(.*?)```", text, re.S):
        if lang == "python":
            out.append(("python", body))
        elif lang == "bash":
            for line in body.replace("\\\n", " ").splitlines():
                line = line.split(" #")[0].strip() if not line.startswith("#") else ""
                if line and not line.startswith(INSTALL):
                    out.append(("bash", line))
    return out


def part(name: str, which: int) -> str:
    """The page's text above its section that runs on its own (0) or that section (1)."""
    text = (ROOT / "docs" / name).read_text()
    cut = ON_THEIR_OWN.get(name)
    if cut is None:
        return text if which == 0 else ""
    head, tail = text.split(cut, 1)
    return head if which == 0 else cut + tail


def run_steps(name: str, page: str, cwd: Path) -> list[tuple[str, str]]:
    """Run the steps of ``page`` (a page's text) in ``cwd``: (step, its output) of each."""
    ran = []
    for lang, text in steps(page):
        if lang == "python":
            call = [sys.executable, "-c", text]
        else:
            call = shlex.split(text)
            call[0] = str(Path(sys.executable).with_name(call[0]))
        r = subprocess.run(call, cwd=cwd, capture_output=True, text=True, timeout=900)
        assert r.returncode == 0, f"{name}: {text!r} exited {r.returncode}:\n{r.stderr[-3000:]}"
        ran.append((text, r.stdout + r.stderr))
    return ran


@pytest.mark.parametrize("name", ["getting-started.md", "own-data.md"])
def test_the_tutorials_commands_run_as_written(name, tmp_path):
    page = part(name, 0)
    ran = run_steps(name, page, tmp_path)
    assert len(ran) >= 6  # the page's commands were found, not skipped
    if name == "getting-started.md":
        assert (tmp_path / "results" / "demo").is_dir()
        assert (tmp_path / "reports" / "demo" / "index.html").is_file()
        assert (tmp_path / "reports" / "demo" / "explorer.html").is_file()
    else:
        # The dry run prints what the page shows it printing.
        shown = re.search(r"dry_run=true\n```\n\nA dry run.*?```\n(.*?)```", page,
                          re.S).group(1)
        dry = next(out for text, out in ran if text.endswith("dry_run=true"))
        for line in shown.splitlines():
            line = line.strip()
            if line.startswith("data /home/you/"):
                line = line.replace("/home/you/", str(tmp_path.resolve()) + "/", 1)
            assert line in dry, (line, dry)
        assert (tmp_path / "sensor.csv").is_file()
        assert (tmp_path / "reports" / "sensor" / "index.html").is_file()
        assert (tmp_path / "results" / "sensor").is_dir()


@pytest.mark.parametrize("name", sorted(ON_THEIR_OWN))
def test_the_tutorials_sections_that_stand_alone_run_as_written(name, tmp_path):
    ran = run_steps(name, part(name, 1), tmp_path)
    assert len(ran) >= 3 and all(text.startswith("esnsweep") for text, _ in ran)
