"""The reproduction matrix (issue 13): suites of sweep lines, their readings, verdicts with
bootstrap intervals per reading, parquet + HTML; and the commands as a user types them."""

import json
import os
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from esnsweep.report import matrix
from esnsweep.report.expectations import Clauses
from esnsweep.runtime.config import ConfigError
from esnsweep.runtime.plan import plan

ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}


def run(*args, cwd, module="esnsweep"):
    cmd = [sys.executable, "-m", module, *args] if module == "esnsweep" else [
        sys.executable, "-c", "import sys; from esnsweep.cli.main import matrix_main; "
        "sys.exit(matrix_main(sys.argv[1:]))", *args]
    return subprocess.run(cmd, cwd=cwd, env=ENV, capture_output=True, text=True, timeout=600)


def test_a_suite_is_the_union_of_its_lines_crossed_with_the_command_line():
    jobs = plan(["grid.noise_level=1e-4,1e-3", "report=false", "sweep=reproduction/x",
                 "grid.replicates=5", "grid.replicates=2"], None,
                ["sweep=a task.scheme=s1,s2", "sweep=b"])
    assert jobs == [
        ["sweep=a", "task.scheme=s1", "grid.noise_level=[0.0001,0.001]", "report=False",
         "grid.replicates=2"],
        ["sweep=a", "task.scheme=s2", "grid.noise_level=[0.0001,0.001]", "report=False",
         "grid.replicates=2"],
        ["sweep=b", "grid.noise_level=[0.0001,0.001]", "report=False", "grid.replicates=2"],
    ]  # the suite's own sweep= is dropped; the later grid.replicates wins
    with pytest.raises(ConfigError, match="names no sweep"):
        plan([], None, ["task.scheme=s1"])


def test_readings_find_each_jobs_folder_and_rows():
    (proposal,) = matrix.readings("reproduction/sine/proposal")
    assert proposal.label == "proposal" and len(proposal.jobs) == 2
    assert [j.networks for j in proposal.jobs] == [11, 100]
    cells = matrix.readings("reproduction/sine/feedback_noise")
    assert len(cells) == 12  # 3 feedback scales x 4 noise levels, one reading each
    one = next(r for r in cells if r.label == "grid.feedback_range=0.1 grid.noise_level=1e-4")
    assert one.jobs[0].select == {"feedback_range": 0.1, "noise_level": 1e-4}
    assert one.jobs[0].networks == 11 and one.jobs[1].networks == 100
    assert one.command == "esnsweep -m sweep=reproduction/sine/feedback_noise"


def test_resample_draws_networks_within_their_cells():
    df = pd.DataFrame({"sweep_name": "s", "scheme": "a",
                       "spectral_radius": np.repeat([0.5, 0.9], [3, 5]),
                       "nrmse": np.arange(8.0)})
    r = matrix.resample(df, np.random.default_rng(0))
    assert (r.groupby("spectral_radius").size() == [3, 5]).all()
    assert set(r.loc[r["spectral_radius"] == 0.5, "nrmse"]) <= {0.0, 1.0, 2.0}
    assert set(r.loc[r["spectral_radius"] == 0.9, "nrmse"]) <= {3.0, 4.0, 5.0, 6.0, 7.0}
    again = matrix.resample(df, np.random.default_rng(0))
    assert r.equals(again)  # seeded


def test_the_deciding_figure_is_the_first_failing_clause():
    c = Clauses()
    c.add("a", True, "", 1.0)
    c.add("b", None, "cannot")
    c.add("c", False, "", 3.0)
    assert c.expectation("E", "t").figure() == ("c", 3.0)
    c = Clauses()
    c.add("a", True, "", 1.0)
    c.add("c", True, "", 3.0)
    assert c.expectation("E", "t").figure() == ("a", 1.0)


def test_motor_rows_are_judged_per_set_and_scheme():
    motor = __import__("esnsweep.studies.motor.matrix", fromlist=["verdicts"])
    rng = np.random.default_rng(1)
    rows = []
    for name, n_units, fb in (("motor_primitives/set1", [20], [0.01, 0.05, 0.09]),
                              ("motor_primitives/set2", [10, 20], [1e-15, 0.1, 1.0])):
        for sr in (0.8, 0.9, 1.0):
            for n in n_units:
                for r in fb:
                    for k in range(10):
                        rows.append({"sweep_name": name, "scheme": "task_rel",
                                     "spectral_radius": sr, "connectivity": 0.9,
                                     "feedback_range": r, "n_units": n,
                                     "nrmse": 10 ** rng.normal(-1, 0.5), "status": "ok"})
    keys = [k for k, _ in motor.verdicts(pd.DataFrame(rows), None)]
    assert {"E-A1 set 1", "E-A3 set 1", "E-A4 set 1", "E-A7 set 1 task_rel", "E-A4 set 2",
            "E-A5 set 2", "E-A6 set 2", "E-A7 set 2 task_rel", "E-A12 set 2"} <= set(keys)
    assert len(keys) == len(set(keys))


def test_single_run_of_a_suite_is_refused(tmp_path):
    r = run("sweep=reproduction/sine/proposal", cwd=tmp_path)
    assert r.returncode == 2 and r.stderr.count("\n") == 1
    assert "is a suite of 2 sweep lines" in r.stderr
    assert "esnsweep -m sweep=reproduction/sine/proposal" in r.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.long
def test_matrix_end_to_end_from_a_suites_results(tmp_path):
    r = run("-m", "sweep=reproduction/sine/proposal", "progress=false", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    r = run("sine", "--resamples", "20", "--out", "m", cwd=tmp_path, module="matrix")
    assert r.returncode == 0, r.stderr
    m = pd.read_parquet(tmp_path / "m" / "matrix.parquet")
    prop = m[m["reading"] == "proposal"].set_index("row")
    assert set(prop.index) == {"E-C1", "E-C2a", "E-C2b"}
    assert set(prop["result"]) <= {"reproduced", "not reproduced"}
    # The proposed cell learns the warm-up far below 1e-7 (README: 100 % of the resamples).
    assert prop.loc["E-C1", "result"] == "reproduced" and prop.loc["E-C1", "reproduced_share"] == 1
    label, holds, figure = json.loads(prop.loc["E-C1", "clauses"])[0]
    assert holds is True and figure == prop.loc["E-C1", "figure"]
    c2 = prop.loc["E-C2a"]
    assert c2["figure_low"] <= c2["figure"] <= c2["figure_high"] and c2["resamples"] == 20
    assert 0 <= c2["reproduced_share"] <= 1 and c2["networks"] == 111
    # The other suite was not run: its readings say so, with the command that runs them.
    other = m[m["suite"] == "reproduction/sine/feedback_noise"]
    assert len(other) == 12 and set(other["result"]) == {"not run"}
    page = (tmp_path / "m" / "index.html").read_text()
    assert "Reproduction matrix" in page and "esnsweep -m sweep=reproduction/sine/feedback_noise" \
        in page and "What decides each expectation" in page
    (tmp_path / "m" / "index.html").unlink()
    r = run("--render-only", "--out", "m", cwd=tmp_path, module="matrix")
    assert r.returncode == 0 and (tmp_path / "m" / "index.html").is_file()
    # A mistake is one line and writes nothing.
    r = run("--render-only", "--out", "m3", cwd=tmp_path, module="matrix")
    assert r.returncode == 2 and "needs m3/matrix.parquet" in r.stderr
    assert r.stderr.count("\n") == 1 and not (tmp_path / "m3").exists()
    r = run("nope", "--out", "m2", cwd=tmp_path, module="matrix")
    assert r.returncode == 2 and "study 'nope' has no reproduction matrix" in r.stderr
    assert r.stderr.count("\n") == 1 and not (tmp_path / "m2").exists()


def test_resample_units_keeps_a_units_rows_together_and_counts_copies_apart():
    df = pd.DataFrame({"method": ["a"] * 6 + ["b"] * 2, "controller": [0, 0, 1, 1, 2, 2, 0, 0],
                       "outcome": [1, 1, 0, 0, 1, 0, 5, 5]})
    r = matrix.resample_units(df, ["method"], "controller", np.random.default_rng(3))
    assert (r.groupby("method").size() == [6, 2]).all()
    assert (r.groupby("controller").size() == 2).all()  # each copy: its unit's two rows
    assert r["controller"].nunique() == 4  # renumbered: a unit drawn twice counts twice
    pairs = {tuple(g["outcome"]) for _, g in r[r["method"] == "a"].groupby("controller")}
    assert pairs <= {(1, 1), (0, 0), (1, 0)}
    rows = matrix.resample_units(df, ["method"], None, np.random.default_rng(3))
    assert (rows.groupby("method").size() == [6, 2]).all()
    assert set(rows.loc[rows["method"] == "b", "outcome"]) == {5}


def _warmup_rows(test_mse):
    n = len(test_mse)
    return pd.DataFrame({"sweep_name": "sine/warmup", "scheme": "sine", "network_id": np.arange(n),
                         "feedback_range": 0.01, "noise_level": 1e-5, "spectral_radius": 0.8,
                         "nrmse": 0.1, "test_mse": test_mse, "status": "ok"})


def _recovery_rows(recovered: int, n: int = 100):
    ok = np.arange(n) < recovered
    return pd.DataFrame({"sweep_name": "sine/recovery", "scheme": "sine",
                         "network_id": np.arange(n),
                         "feedback_range": 0.01, "noise_level": 1e-5, "spectral_radius": 0.8,
                         "nrmse": 0.1, "test_mse": 1e-9, "status": "ok", "recovered": ok,
                         "recovery_steps_noise": np.where(ok, 40, -1),
                         "recovery_steps_jump": np.where(ok, 30, -1)})


def test_verdicts_are_pinned_on_tables_built_to_reproduce_and_to_fail(tmp_path):
    """The sine part's cells on synthetic readings: E-C1 (mean test MSE < 1e-7) and E-C2a
    (about 96/100 recover) each reproduced on a table built to, not on one built against,
    in every bootstrap resample; the deciding figure is the table's."""
    part = matrix.part_of("sine")
    rng = np.random.default_rng(0)

    def verdict(rows, row):
        (cell,) = [c for c in matrix.cells("r", rows, part, tmp_path, 20) if c["row"] == row]
        return cell

    good = verdict(_warmup_rows(rng.uniform(1e-9, 5e-9, 11)), "E-C1")
    assert good["result"] == "reproduced" and good["reproduced_share"] == 1.0
    assert good["figure"] < 1e-8
    bad = verdict(_warmup_rows(rng.uniform(1e-6, 5e-6, 11)), "E-C1")
    assert bad["result"] == "not reproduced" and bad["reproduced_share"] == 0.0
    assert bad["figure"] > 1e-6
    good = verdict(_recovery_rows(96), "E-C2a")
    assert good["result"] == "reproduced" and good["figure"] == pytest.approx(0.96)
    bad = verdict(_recovery_rows(50), "E-C2a")
    assert bad["result"] == "not reproduced" and bad["reproduced_share"] == 0.0


def test_what_decides_a_row_is_computed_from_the_matrix_figures():
    """The paragraph under a row states the matrix's own figures: a clause that fails under
    one reading is named with that reading and its figure there, beside the readings where
    it holds; with the clause holding everywhere no failure is named; a study's note may be
    a function of the row's cells."""
    def cell(reading, holds, value):
        return {"study": "sine", "row": "E-C1", "expectation_id": "E-C1", "expectation": "x",
                "reading": reading, "result": "reproduced" if holds else "not reproduced",
                "figure_clause": "mean test MSE < 1e-7", "figure": value,
                "figure_low": value / 2, "figure_high": value * 2,
                "reproduced_share": 0.9 if holds else 0.1, "resamples": 20,
                "clauses": json.dumps([["mean test MSE < 1e-7", holds, value]])}

    m = pd.DataFrame([cell("proposal", True, 3e-9), cell("noise=1e-3", False, 4e-6)])
    text = matrix.decides(m, "E-C1", {"E-C1": "What is open."})
    assert "Reproduced under proposal; not under noise=1e-3." in text
    assert ('"mean test MSE < 1e-7" fails under noise=1e-3 (4e-06); holds under proposal '
            '(3e-09).') in text
    assert "holds in 90% of 20 bootstrap resamples" in text and text.endswith("What is open.")
    m = pd.DataFrame([cell("proposal", True, 3e-9), cell("noise=1e-3", True, 5e-8)])
    text = matrix.decides(m, "E-C1", {"E-C1": lambda sub: f"{len(sub)} readings."})
    assert "fails" not in text and text.endswith("2 readings.")


def test_motor_replays_from_a_few_columns_and_whole_rows_equal_those_from_every_column(
        cfg_factory, tmp_path):
    """The matrix reads ``row_columns`` of every row; the posture test and the probes read
    the whole rows of the networks they replay, and find what they found on every column."""
    import esnsweep
    from esnsweep.report.source import Results
    from esnsweep.runtime import sweep
    from esnsweep.studies.motor import matrix as motor

    cfg = cfg_factory("sweep_name=motor_primitives/set2", "task.scheme=joint_rel",
                      "grid.spectral_radius=[0.6,0.9]", "grid.feedback_range=[1e-15,0.05]",
                      "grid.replicates=3")
    sweep.run(cfg, log=lambda *_: None)
    results = Results(cfg.output_dir)
    lean = results.table(motor.REPRODUCTION.row_columns)
    assert "task_config" not in lean.columns and "nmse_per_output" not in lean.columns
    full = esnsweep.load_results(cfg.output_dir)
    from_lean = motor.prepare(lean, tmp_path / "a", (), results.whole)
    from_full = motor.prepare(full, tmp_path / "b")
    for key in ("posture", "probes"):
        assert len(from_lean[key]) > 0
        pd.testing.assert_frame_equal(from_lean[key], from_full[key])
