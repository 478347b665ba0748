"""A new study is one object and one registration: a minimal example (a delay-line memory
task) registered by hand, configured through --config-dir, swept, reported and rebuilt."""

from dataclasses import dataclass

import numpy as np
import pandas as pd
import pytest
from omegaconf import MISSING

import esnsweep
from esnsweep.core.taskdata import TaskData
from esnsweep.runtime import checks, studies


@dataclass
class DelayTask:
    name: str = "delay"
    delay: int = MISSING


def build(task: dict, esn: dict, seed: int) -> TaskData:
    """u(n) uniform in [-0.5, 0.5] (seeded); d(n) = u(n - delay)."""
    steps = esn["washout"] + esn["sampling"] + esn["test"]
    u = np.random.default_rng(seed).uniform(-0.5, 0.5, steps + 1 + task["delay"])
    d = u[: steps + 1]
    return TaskData("delay", d[:, None], u[task["delay"]:, None], 0, esn["test"],
                    windows=(("test", esn["washout"] + esn["sampling"] + 1, steps + 1),))


def check(task: dict, esn: dict, grid: dict) -> None:
    checks.integer("task.delay", task["delay"], low=1)


DELAY = studies.Study(name="delay", schema=DelayTask, build=build, check=check,
                      columns=lambda task, data: {"delay": int(task["delay"])})


@pytest.fixture
def delay_study(tmp_path):
    studies.register(DELAY)
    conf = tmp_path / "conf"
    (conf / "task").mkdir(parents=True)
    (conf / "sweep").mkdir()
    (conf / "task" / "delay.yaml").write_text("defaults:\n  - base_delay\n  - _self_\ndelay: 2\n")
    (conf / "sweep" / "delay.yaml").write_text(
        "# @package _global_\ndefaults:\n  - override /task: delay\nsweep_name: delay\n"
        "grid:\n  spectral_radius: [0.5, 0.9]\n  connectivity: [0.5]\n  feedback_range: [0.0]\n"
        "  n_units: [20]\n  input_scaling: [1.0]\n  replicates: 3\n"
        "esn:\n  washout: 50\n  sampling: 300\n  test: 100\n")
    yield conf
    studies._STUDIES.pop("delay", None)


def test_a_registered_study_sweeps_reports_and_rebuilds(delay_study, tmp_path, monkeypatch):
    from esnsweep.cli.main import main

    monkeypatch.chdir(tmp_path)
    args = ["--config-dir", str(delay_study), "sweep=delay", "workers=1", "progress=false"]
    assert main([*args, "task.delay=0"]) == 2  # its own check, one line
    assert main(args) == 0
    df = esnsweep.load_results(tmp_path / "results" / "delay")
    assert len(df) == 6 and set(df["task"]) == {"delay"} and set(df["delay"]) == {2}
    assert (df["scheme"] == "delay").all() and (df["status"] == "ok").sum() == 6
    # A reservoir with input learns a 2-step delay far better than chance (NRMSE ~ 1).
    assert df["nrmse"].median() < 0.5
    html = (tmp_path / "reports" / "delay" / "index.html").read_text()
    assert "delay — delay: test MSE of 6 networks" in html
    net = esnsweep.rebuild(df.iloc[0])
    assert net.W.shape == (20, 20) and net.W_in.shape == (20, 1)
    pd.testing.assert_series_equal(df["network_id"], pd.Series(range(6)), check_names=False)


def test_a_rerun_line_of_a_study_outside_the_package_reruns_it(delay_study, tmp_path):
    """A study loaded from a module of the user's (ESNSWEEP_STUDIES, PYTHONPATH) with its
    task and sweep in --config-dir: esnsweep-best's line carries all three and, run in a
    clean environment elsewhere, gives its row bit for bit."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    here = Path(__file__).resolve().parent
    clean = {k: v for k, v in os.environ.items()
             if k not in ("PYTHONPATH", studies.STUDIES_ENV)}
    mine = {**clean, studies.STUDIES_ENV: "test_studies:DELAY", "PYTHONPATH": str(here)}
    work = tmp_path / "work"
    work.mkdir()
    r = subprocess.run([sys.executable, "-m", "esnsweep", "--config-dir", str(delay_study),
                        "sweep=delay", "workers=1", "progress=false", "report=false"],
                       cwd=work, env=mine, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    df = esnsweep.load_results(work / "results" / "delay")
    r = subprocess.run([sys.executable, "-m", "esnsweep.cli.best", str(work / "results" / "delay"),
                        "--top", "1"], cwd=work, env=clean, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    (line,) = [ln.strip() for ln in r.stdout.splitlines() if ln.startswith("  ")]
    assert line.startswith(f"{studies.STUDIES_ENV}=test_studies:DELAY PYTHONPATH=")
    assert f"--config-dir {delay_study}" in line
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    done = subprocess.run(f"{line} output_dir=again workers=1 progress=false report=false",
                          shell=True, cwd=elsewhere, env={**clean, "PATH": os.environ["PATH"]},
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    (again,) = esnsweep.load_results(elsewhere / "again").itertuples()
    row = df.loc[df["nrmse"].idxmin()]
    assert again.nrmse == row.nrmse and again.train_nrmse == row.train_nrmse
    assert again.rng_stream == row.rng_stream and again.delay == row.delay
