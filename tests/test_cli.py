"""The command line as a user meets it: one-line errors, exit status, nothing written."""

import os
import subprocess
import sys

import pandas as pd
import pytest
from conftest import FAST, esnsweep_in_process, in_process

ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}


def esnsweep(*args, cwd):
    return subprocess.run([sys.executable, "-m", "esnsweep", *args], cwd=cwd, env=ENV,
                          capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("args,fragment", [
    (["sweep=nope"], "sweep='nope' is not a sweep"),
    (["sweep=motor_primitives/set9"], "demo, motor_primitives/regularised/set1, motor_primitives/regularised/set2"),
    (["task.scheme=jointabs"], "task.scheme='jointabs' is not one of"),
    (["grid.spectral_radius=[0]"], "grid.spectral_radius value 0"),
    (["grid.connectivity=[0,0.5]"], "grid.connectivity value 0"),
    (["grid.n_units=[]"], "grid.n_units=[] is empty"),
    (["grid.feedback_range=[-1]"], "grid.feedback_range value -1"),
    (["grid.spectral_radious=[0.5]"], "grid.spectral_radious"),
    (["--frobnicate"], "is not an option or a KEY=VALUE override"),
    (["esn.matrix=csr"], "esn.matrix='csr' is not one of auto, dense, sparse"),
])
def test_bad_input_one_line_exit_2_nothing_written(args, fragment, tmp_path):
    r = esnsweep(*args, cwd=tmp_path)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("esnsweep: error:") and fragment in lines[0]
    assert "Traceback" not in r.stderr
    assert list(tmp_path.iterdir()) == []


def test_output_dir_that_is_a_file(tmp_path):
    (tmp_path / "f").write_text("x")
    r = esnsweep_in_process("output_dir=f", cwd=tmp_path)
    assert r.returncode == 2 and "output_dir='f' is a file" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_dry_run_prints_counts_and_writes_nothing(tmp_path):
    r = esnsweep_in_process("sweep=motor_primitives/set3", "dry_run=true", cwd=tmp_path)
    assert r.returncode == 0
    assert "total: 19,600 networks" in r.stdout and "n_units= 100:   2,800 networks" in r.stdout
    assert list(tmp_path.iterdir()) == []


def test_run_then_refuse_other_sweep_then_overwrite(tmp_path):
    base = [*FAST, "grid.spectral_radius=[0.8]", "grid.feedback_range=[0.01,1.0]", "grid.n_units=[20]",
            "grid.replicates=3", "output_dir=out"]
    r = esnsweep_in_process(*base, "report=true", "report_dir=rep", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    df = pd.read_parquet(tmp_path / "out")
    assert len(df) == 6 and set(df["status"]) <= {"ok", "diverged"}
    assert (df["status"] == "ok").sum() >= 3  # the sweep learned, it did not just diverge
    assert (tmp_path / "rep" / "index.html").exists()
    r = esnsweep_in_process(*base, "seed=5", cwd=tmp_path)
    assert r.returncode == 2 and "holds another sweep" in r.stderr and "overwrite=true" in r.stderr
    r = esnsweep_in_process(*base, "seed=5", "overwrite=true", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (pd.read_parquet(tmp_path / "out")["seed"] == 5).all()


@pytest.mark.parametrize("workers", ["1", "2"])
def test_memory_budget_too_small_one_line_nothing_written(workers, tmp_path):
    r = esnsweep(*FAST, f"workers={workers}", "memory_budget_mb=0.01", "output_dir=out",
                 cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "memory_budget_mb=0.01 is too small" in lines[0]
    assert list(tmp_path.iterdir()) == []


def test_parent_of_workers_does_not_import_jax(tmp_path):
    """With worker processes the parent only checks, opens the folder and supervises; JAX
    (a second of start-up) is imported by the workers alone."""
    args = [*FAST, "workers=2", "grid.replicates=2", "output_dir=out"]
    code = (f"import sys, esnsweep.cli.main; rc = esnsweep.cli.main.main({args!r}); "
            "print(rc, 'jax' in sys.modules)")
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=ENV, capture_output=True,
                       text=True, timeout=300)
    assert r.stdout.strip().splitlines()[-1] == "0 False", r.stdout + r.stderr
    assert len(pd.read_parquet(tmp_path / "out")) > 0


@pytest.fixture(scope="module")
def bad_inputs(tmp_path_factory):
    """A file, an empty folder, a folder of another tool's parquet (named as a Spark job
    names its parts) and a results folder with a truncated part."""
    root = tmp_path_factory.mktemp("bad")
    (root / "file.txt").write_text("not a results folder\n")
    (root / "empty").mkdir()
    (root / "foreign").mkdir()
    pd.DataFrame({"x": [1, 2]}).to_parquet(root / "foreign" / "part-00000-1a2b.parquet")
    r = esnsweep_in_process(*FAST, "grid.spectral_radius=[0.8]", "grid.feedback_range=[0.01]",
                            "grid.n_units=[8]", "grid.replicates=2", "output_dir=truncated",
                            cwd=root)
    assert r.returncode == 0, r.stderr
    (part,) = (root / "truncated").glob("part-*.parquet")
    part.write_bytes(part.read_bytes()[:300])
    return root


def _one_line(r, prog):
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, r.stdout + r.stderr
    assert lines[0].startswith(f"{prog}: error: ") and "Traceback" not in r.stderr
    return lines[0]


@pytest.mark.parametrize("prog", ["esnsweep-best", "esnsweep-report"])
@pytest.mark.parametrize("what,fragment", [
    ("file.txt", "is not a readable parquet file"),
    ("empty", "holds no esnsweep parquet parts"),
    ("foreign", "is a parquet file but not esnsweep results"),
    ("truncated", "is not a readable parquet file (truncated"),
    ("missing", "does not exist"),
])
def test_result_readers_refuse_bad_input_in_one_line(bad_inputs, tmp_path, prog, what,
                                                     fragment):
    from esnsweep.cli import best, main

    if prog == "esnsweep-best":
        r = in_process(best.main, str(bad_inputs / what), cwd=tmp_path)
    else:
        r = in_process(main.report_main, str(bad_inputs / what), "--out", str(tmp_path / "rep"),
                       cwd=tmp_path)
    assert fragment in _one_line(r, prog)
    assert not (tmp_path / "rep").exists()


@pytest.mark.parametrize("what,outcome", [
    ("file.txt", "is a file"),
    ("empty", None),  # an empty folder takes the sweep
    ("foreign", "holds parquet files that are not esnsweep results"),
    ("truncated", None),  # the damaged part is recomputed
])
def test_the_sweep_command_on_the_same_inputs(bad_inputs, tmp_path, what, outcome):
    import shutil

    target = tmp_path / what
    src = bad_inputs / what
    shutil.copytree(src, target) if src.is_dir() else shutil.copy(src, target)
    r = esnsweep_in_process(*FAST, "grid.spectral_radius=[0.8]", "grid.feedback_range=[0.01]",
                            "grid.n_units=[8]", "grid.replicates=2", f"output_dir={target}",
                            cwd=tmp_path)
    if outcome is None:
        assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr
        assert len(pd.read_parquet(target)) == 2
    else:
        assert outcome in _one_line(r, "esnsweep")


@pytest.mark.parametrize("what,fragment", [
    ("file.txt", "is a file; give a folder"),
    ("empty", "--render-only needs"),
    ("foreign", "is not a reproduction matrix"),
    ("truncated", "is not a readable parquet file"),
])
def test_the_matrix_command_refuses_bad_input_in_one_line(bad_inputs, tmp_path, what, fragment):
    import shutil

    out = tmp_path / "out"
    src = bad_inputs / what
    if src.is_dir():
        out.mkdir()
        for p in src.glob("*.parquet"):  # the folder's parquet as a matrix.parquet
            shutil.copy(p, out / "matrix.parquet")
    else:
        shutil.copy(src, out)
    from esnsweep.cli import main

    r = in_process(main.matrix_main, "--render-only", "--out", str(out), cwd=tmp_path)
    assert fragment in _one_line(r, "esnsweep-matrix")


def test_a_small_job_starts_no_worker_and_a_large_one_uses_the_cores(tmp_path):
    from esnsweep.runtime import config, store
    from esnsweep.runtime import resources

    auto = [a for a in FAST if not a.startswith("workers=")]
    r = esnsweep(*auto, "grid.spectral_radius=[0.8]", "grid.n_units=[8]", "grid.replicates=2",
                 "output_dir=small", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    (run,) = store.read_index(tmp_path / "small")["runs"]
    assert run["in_worker"] is False and run["computed"] == 10  # this process, no worker
    large = config.validate(config.compose(["sweep=motor_primitives/set1"]))
    assert resources.workers_for(large, set(), 2) == 2
    assert resources.workers_for(large, set(range(11_300)), 2) == 1  # 40 left to compute


def test_a_data_task_counts_its_own_steps_for_the_workers(monkeypatch):
    """workers=auto weighs a data task's compute by its series' steps (NARMA10: 4,000), not
    by the esn phases (1,400): 256 networks of 100 units are worth a second worker."""
    from esnsweep.runtime import config, resources, studies, sweep

    cfg = config.validate(config.compose([
        "sweep=benchmarks/narma10", "grid.n_units=[100]", "grid.connectivity=[0.1]",
        "grid.spectral_radius=[0.9]", "grid.leak_rate=[1.0]", "grid.input_scaling=[0.5]",
        "grid.ridge=[1e-6]", "grid.replicates=256"]))
    data = studies.task_data(cfg)
    assert data.steps * data.n_sequences == 4000
    assert resources.workers_for(cfg, set(), 2) == 1
    assert resources.workers_for(cfg, set(), 2, 4000) == 2
    monkeypatch.setattr(resources, "resolve_workers", lambda cfg: 2)
    monkeypatch.setattr(resources, "visible_gpus", lambda: [])
    assert sweep.worker_count(cfg, set(), data) == 2
    assert sweep.worker_count(cfg, set(range(200)), data) == 1  # 56 left to compute


FAST_EXIT = """
import logging, sys, threading, time
from esnsweep.cli.main import console

def command():
    handler = logging.FileHandler(sys.argv[1])  # flushed by logging's atexit hook only
    handler.flush = lambda: None
    log = logging.getLogger("t")
    log.addHandler(handler)
    log.warning("logged")
    sys.stdout.write("no newline")  # buffered: a pipe
    if sys.argv[3] == "thread":
        def late():
            time.sleep(0.5)
            open(sys.argv[2], "w").write("done")
        threading.Thread(target=late).start()
    return 3

console(command)()
"""


@pytest.mark.parametrize("thread", ["none", "thread"])
def test_console_scripts_exit_fast_and_lose_nothing(thread, tmp_path):
    """The console scripts end with os._exit after the atexit hooks and a flush: the exit
    status, buffered output, logging's last records and (a thread still running) the
    thread's work all survive."""
    log, marker = tmp_path / "log.txt", tmp_path / "thread.txt"
    out = subprocess.run([sys.executable, "-c", FAST_EXIT, str(log), str(marker), thread],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 3, out.stderr
    assert out.stdout == "no newline"
    assert log.read_text().strip() == "logged"
    assert marker.exists() == (thread == "thread")
    if thread == "thread":
        assert marker.read_text() == "done"
