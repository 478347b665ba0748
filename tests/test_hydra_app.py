"""esnsweep as the Hydra application a Hydra user expects: flags, schema, folders, multirun."""

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import pandas as pd
import pytest
from conftest import FAST, esnsweep_in_process, esnsweep_process, overrides_of, results_in

import esnsweep
from esnsweep.runtime import config, store

ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}


def esnsweep_cli(*args, cwd, timeout=300, env=None):
    return subprocess.run([sys.executable, "-m", "esnsweep", *args], cwd=cwd, env=env or ENV,
                          capture_output=True, text=True, timeout=timeout)


def one_line_error(r, fragment):
    assert r.returncode == 2, r.stdout + r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("esnsweep: error:"), r.stderr
    assert fragment in lines[0], lines[0]
    assert "Traceback" not in r.stderr


SMALL = [*FAST, "grid.spectral_radius=[0.6,0.9]", "grid.feedback_range=[1e-15,0.05]",
         "grid.n_units=[6,12]", "grid.replicates=2"]


# -- Hydra's flags ---------------------------------------------------------------------------
def test_help_lists_sweeps_and_groups_then_hydra_flags(tmp_path):
    r = esnsweep_cli("--help", cwd=tmp_path)
    assert r.returncode == 0
    assert "motor_primitives/set3" in r.stdout and "sine/warmup" in r.stdout
    assert "Tasks (task=NAME): motor_primitives, navigation, series, sine" in r.stdout
    assert "--multirun,-m" in r.stdout and "--hydra-help" in r.stdout
    r = esnsweep_cli("--hydra-help", cwd=tmp_path)
    assert r.returncode == 0 and "hydra/launcher" in r.stdout and "hydra/sweeper" in r.stdout
    assert "esnsweep" in r.stdout
    assert list(tmp_path.iterdir()) == []


def test_cfg_package_info_completion(tmp_path):
    r = esnsweep_in_process("--cfg", "job", "sweep=motor_primitives/set1", cwd=tmp_path)
    assert r.returncode == 0 and "sweep_name: motor_primitives/set1" in r.stdout
    assert "hydra:" not in r.stdout
    r = esnsweep_in_process("--cfg", "hydra", cwd=tmp_path)
    assert r.returncode == 0 and "sweeper:" in r.stdout and "EsnsweepSweeper" in r.stdout
    r = esnsweep_in_process("--cfg", "all", cwd=tmp_path)
    assert r.returncode == 0 and "sweep_name: demo" in r.stdout and "hydra:" in r.stdout
    r = esnsweep_in_process("--cfg", "job", "--package", "grid", "grid.n_units=[7]",
                            cwd=tmp_path)
    assert r.returncode == 0 and "n_units:\n- 7" in r.stdout and "sweep_name" not in r.stdout
    r = esnsweep_in_process("--info", "searchpath", cwd=tmp_path)
    assert r.returncode == 0 and "configs" in r.stdout
    r = esnsweep_in_process("--info", "defaults", "sweep=sine/warmup", cwd=tmp_path)
    assert r.returncode == 0 and "sweep/sine/warmup" in r.stdout
    r = esnsweep_in_process("--shell-completion", "install=bash", cwd=tmp_path)
    assert r.returncode == 0 and "complete" in r.stdout
    assert list(tmp_path.iterdir()) == []


def test_config_dir_and_config_name(tmp_path):
    extra = tmp_path / "extra" / "sweep"
    extra.mkdir(parents=True)
    (extra / "mine.yaml").write_text("# @package _global_\nsweep_name: mine\n"
                                     "grid:\n  n_units: [5, 7]\n  replicates: 3\n")
    r = esnsweep_in_process("--config-dir", str(tmp_path / "extra"), "sweep=mine", "dry_run=true",
                            cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "sweep mine" in r.stdout and "n_units=   7" in r.stdout
    r = esnsweep_in_process("-cn", "config", "-cp", str(config.CONFIG_DIR), "dry_run=true",
                            cwd=tmp_path)
    assert r.returncode == 0 and "total: 1,400 networks" in r.stdout, r.stderr
    r = esnsweep_in_process("-cn", "nope", "dry_run=true", cwd=tmp_path)
    one_line_error(r, "nope")


def test_run_records_hydra_files_beside_the_results_and_honours_run_dir(tmp_path):
    r = esnsweep_cli(*SMALL, "output_dir=out", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    record = tmp_path / "out.esnsweep"  # Hydra's record of the run is in the results' record
    for name in ("config.yaml", "hydra.yaml", "overrides.yaml"):
        assert (record / ".hydra" / name).is_file()
    assert "grid.n_units=[6,12]" in (record / ".hydra" / "overrides.yaml").read_text()
    assert sorted(p.suffix for p in (tmp_path / "out").iterdir()) == [".parquet"] * 2
    r = esnsweep_cli(*SMALL, "hydra.verbose=true", "hydra.run.dir=runs/one", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    run = tmp_path / "runs" / "one"  # hydra.run.dir moves Hydra's record, not the results
    assert (run / ".hydra" / "overrides.yaml").is_file()
    (results,) = results_in(tmp_path / "results")
    assert len(pd.read_parquet(results)) == 16 and not list(run.glob("*.parquet"))


# -- the schema ------------------------------------------------------------------------------
@pytest.mark.parametrize("override,fragment", [
    ("+newkey=1", "newkey is not a key"),
    ("++newkey=1", "newkey is not a key"),
    ("+grid.spectral_radus=[0.5]", "grid.spectral_radus is not a key; did you mean "
                                   "grid.spectral_radius?"),
    ("grid.spectral_radus=[0.5]", "grid.spectral_radus is not a key; did you mean"),
    ("task.schem=joint_abs", "task.schem is not a key; did you mean task.scheme?"),
    ("+task.extra=1", "task.extra is not a key"),
    ("+esn.leak=0.5", "esn.leak is not a key"),
    ("seed=abc", "seed='abc' is not allowed"),
    ("task.elbow=1.5", "task.elbow='1.5' is not allowed"),
    ("grid.replicates=two", "grid.replicates='two' is not allowed"),
    ("report=maybe", "report='maybe' is not allowed"),
    ("~grid.n_units", "cannot be deleted"),
    ("task=sine", "task.scheme is not a key"),
    ("task=nope", "task='nope' is not an option of task; available: motor_primitives"),
    ("sweep=nope", "sweep='nope' is not a sweep; available: benchmarks/henon,"),
    ("hydra/launcher=nope", "hydra/launcher='nope' is not an option"),
    ("grid.spectral_radius=0.5,0.9", "is ambiguous: a list is grid.spectral_radius=[0.5,0.9]"),
    ("frobnicate", "cannot parse the overrides"),
    ("hydra.job.chdir=true", "hydra.job.chdir=true is not supported"),
])
def test_unknown_keys_and_wrong_types_are_one_line(override, fragment, tmp_path):
    one_line_error(esnsweep_in_process(override, cwd=tmp_path), fragment)
    assert list(tmp_path.iterdir()) == []


def test_one_value_is_a_one_value_axis(tmp_path):
    scalar = config.validate(config.compose(["grid.spectral_radius=0.5", "grid.n_units=12"]))
    listed = config.validate(config.compose(["grid.spectral_radius=[0.5]", "grid.n_units=[12]"]))
    assert scalar.grid == listed.grid and scalar.grid["spectral_radius"] == [0.5]
    assert scalar.identity() == listed.identity() and scalar.output_dir == listed.output_dir


def test_bad_flag_values_are_one_line(tmp_path):
    one_line_error(esnsweep_cli("--cfg", "nope", cwd=tmp_path), "--cfg")
    one_line_error(esnsweep_cli("--frobnicate", cwd=tmp_path), "'--frobnicate'")


# -- folders ---------------------------------------------------------------------------------
def test_distinct_runs_get_distinct_folders(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)

    def cfg(*o):
        return config.validate(config.compose(list(o)))

    plain = cfg("sweep=motor_primitives/set2")
    variant = cfg("sweep=motor_primitives/set2", "grid.n_units=[10,15]", "grid.replicates=5",
                  "task.scheme=joint_abs")
    assert str(plain.output_dir) == "results/motor_primitives/set2"
    assert str(plain.report_dir) == "reports/motor_primitives/set2"
    assert str(variant.output_dir) == ("results/motor_primitives/set2,grid.n_units=10_15,"
                                       "grid.replicates=5,task.scheme=joint_abs")
    assert variant.report_dir.name == variant.output_dir.name
    # A key set to the sweep's own value changes nothing, so it names no folder either.
    assert cfg("sweep=motor_primitives/set2", "task.scheme=task_rel", "seed=0").output_dir == \
        plain.output_dir
    assert "esn.washout=50" in str(cfg("sweep=sine/warmup", "esn.washout=50").output_dir)
    assert str(cfg("sweep=sine/warmup", "esn.washout=100").output_dir) == "results/sine/warmup"
    # Order, spelling and where/how keys do not matter; output_dir/report_dir name exactly.
    same = cfg("task.scheme=joint_abs", "workers=1", "grid.replicates=5", "chunk_size=64",
               "sweep=motor_primitives/set2", "grid.n_units=[10, 15]")
    assert same.output_dir == variant.output_dir
    exact = cfg("sweep=motor_primitives/set2", "task.scheme=joint_abs", "output_dir=/data/x",
                "report_dir=/data/r")
    assert str(exact.output_dir) == "/data/x" and str(exact.report_dir) == "/data/r"


def test_variant_run_does_not_collide_with_plain_run(tmp_path):
    base = [a for a in SMALL if not a.startswith("report")]
    assert esnsweep_in_process(*base, cwd=tmp_path).returncode == 0
    r = esnsweep_in_process(*base, "grid.replicates=1", "task.scheme=joint_abs", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    folders = [p.name for p in results_in(tmp_path / "results")]
    assert len(folders) == 2 and all(len(pd.read_parquet(tmp_path / "results" / f)) > 0
                                     for f in folders)


def test_unwritable_report_dir_is_refused_before_compute(tmp_path):
    (tmp_path / "f").write_text("x")
    r = esnsweep_in_process(*[a for a in SMALL if a != "report=false"], "report=true",
                            "report_dir=f/rep", "output_dir=out", cwd=tmp_path)
    one_line_error(r, "report_dir='f/rep' is not writable")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f"]


# -- multirun --------------------------------------------------------------------------------
def test_multirun_is_one_batched_job_equal_to_the_list_run(tmp_path):
    base = [*FAST, "grid.feedback_range=[1e-15,0.05]", "grid.replicates=2"]
    r = esnsweep_in_process("-m", *base, "grid.spectral_radius=0.5,0.9", "grid.n_units=6,12",
                            "output_dir=multi", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "1 batched job(s), 1 shard job(s)" in r.stdout + r.stderr
    r = esnsweep_in_process(*base, "grid.spectral_radius=[0.5,0.9]", "grid.n_units=[6,12]",
                            "output_dir=single", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    multi, single = (esnsweep.load_results(tmp_path / d) for d in ("multi", "single"))
    assert len(multi) == 16
    pd.testing.assert_frame_equal(multi, single, check_exact=True)
    # Without output_dir both spell the same folder: the list run resumes the multirun's.
    a = config.validate(config.compose(["grid.spectral_radius=[0.5,0.9]"]))
    assert a.output_dir.name == "demo,grid.spectral_radius=0.5_0.9"


def test_multirun_over_static_keys_one_job_each_and_one_report(tmp_path):
    r = esnsweep_in_process("-m", *[a for a in SMALL if a != "report=false"], "report=true",
                            "task.scheme=task_rel,joint_abs", "hydra.sweep.dir=mr", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "2 batched job(s)" in r.stdout + r.stderr
    results = results_in(tmp_path / "results")  # task_rel is the demo's own scheme
    assert sorted(overrides_of(p).count("task.scheme=joint_abs") for p in results) == [0, 1]
    reports = list((tmp_path / "reports").iterdir())
    assert len(reports) == 1 and len(reports[0].name) < 120  # long: a digest of the suffix
    html = (reports[0] / "index.html").read_text()
    assert "task_rel" in html and "joint_abs" in html
    assert (tmp_path / "mr" / "multirun.yaml").is_file()
    assert (tmp_path / "mr" / "0" / ".hydra" / "overrides.yaml").is_file()


def test_multirun_mistakes_write_nothing(tmp_path):
    one_line_error(esnsweep_in_process("-m", "grid.connectivity=0.5,1.5", cwd=tmp_path),
                   "grid.connectivity value 1.5")
    one_line_error(esnsweep_in_process("-m", "grid.spectral_radius=interval(0.1,1)",
                                       cwd=tmp_path),
                   "takes values, not intervals")
    one_line_error(esnsweep_in_process("-m", "seed=1,2", "output_dir=same", cwd=tmp_path),
                   "would write different sweeps into output_dir='same'")
    one_line_error(esnsweep_in_process("-m", "hydra.sweeper.shards=0", cwd=tmp_path),
                   "hydra.sweeper.shards=0")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("launcher,extra", [("submitit_slurm", "slurm"), ("ray", "ray")])
def test_missing_launcher_names_the_extra(launcher, extra):
    from hydra.errors import MissingConfigException

    e = MissingConfigException(f"In 'hydra/config': Could not find 'hydra/launcher/{launcher}'"
                               "\n\nAvailable options in 'hydra/launcher':\n\tbasic\n",
                               missing_cfg_file=f"hydra/launcher/{launcher}")
    assert config.hydra_error_line(e) == (f"hydra/launcher={launcher} is not installed; "
                                          f"install it with pip install 'esnsweep[{extra}]'")


def test_multirun_dry_run_shows_jobs_and_shards(tmp_path):
    r = esnsweep_in_process("-m", "sweep=motor_primitives/set1,motor_primitives/set2",
                            "dry_run=true", "hydra.sweeper.shards=3", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "total: 11,340 networks" in r.stdout and "total: 30,800 networks" in r.stdout
    assert "3 shard jobs of 10,266-10,267 networks" in r.stdout
    assert list(tmp_path.iterdir()) == []


def test_basic_sweeper_gives_one_job_per_point(tmp_path):
    r = esnsweep_in_process("-m", *SMALL, "hydra/sweeper=basic", "grid.spectral_radius=0.6,0.9",
                            cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    folders = [p.name for p in results_in(tmp_path / "results")]
    radii = [o for f in folders for o in overrides_of(tmp_path / "results" / f).split()
             if o.startswith("grid.spectral_radius=")]
    assert len(folders) == 2 and sorted(radii) == ["grid.spectral_radius=0.6",
                                                   "grid.spectral_radius=0.9"]
    assert all(len(pd.read_parquet(tmp_path / "results" / f)) == 8 for f in folders)


# -- the results folder as the truth ---------------------------------------------------------
def test_lost_index_and_header_are_rebuilt_from_the_parts(cfg_factory):
    from esnsweep.runtime import sweep

    cfg = cfg_factory("grid.n_units=[6,10]", "grid.replicates=3", "chunk_size=4")
    sweep.run(cfg, log=lambda *_: None)
    ref = esnsweep.load_results(cfg.output_dir)
    # A torn index file, a lost header and index: nothing is recomputed, nothing lost, and
    # the rebuild is said in one line.
    record = store.record_dir(cfg.output_dir)
    (record / "sweep.json").unlink()
    for p in (record / "index").iterdir():
        p.unlink()
    (record / "index" / "torn.json").write_text('{"parts": {"part-')
    messages = []
    s = sweep.run(cfg, log=messages.append)
    assert s["computed"] == 0
    assert any("torn.json is unreadable" in m for m in messages)
    assert any("missing from the index; verified from their metadata and indexed again" in m
               for m in messages)
    index = store.read_index(cfg.output_dir)
    assert index["complete"] and index["rows"] == len(ref)
    pd.testing.assert_frame_equal(esnsweep.load_results(cfg.output_dir), ref, check_exact=True)


def test_deleted_part_is_recomputed_and_counted(tmp_path):
    args = [*SMALL, "chunk_size=4", "output_dir=out", "progress=true"]
    assert esnsweep_in_process(*args, cwd=tmp_path).returncode == 0
    ref = esnsweep.load_results(tmp_path / "out")
    victim = sorted((tmp_path / "out").glob("part-*.parquet"))[1]
    n = len(pd.read_parquet(victim))
    victim.unlink()
    r = esnsweep_in_process(*args, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert f"esnsweep: {n} networks in" in r.stdout and "ETA inf" not in r.stderr
    pd.testing.assert_frame_equal(esnsweep.load_results(tmp_path / "out"), ref, check_exact=True)


@pytest.mark.long(45)
def test_four_shard_processes_lose_and_duplicate_nothing(tmp_path):
    args = [*FAST, "grid.spectral_radius=[0.5,0.7,0.9]", "grid.feedback_range=[1e-15,0.05]",
            "grid.n_units=[6,12]", "grid.replicates=3", "chunk_size=3"]
    total = 36
    for rep in range(3):
        out = f"out{rep}"
        procs = [subprocess.Popen([sys.executable, "-m", "esnsweep", *args, f"output_dir={out}",
                                   f"shard={i}/4"], cwd=tmp_path, env=ENV,
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
                 for i in range(4)]
        for p in procs:
            _, err = p.communicate(timeout=300)
            assert p.returncode == 0, err
        df = esnsweep.load_results(tmp_path / out)
        assert sorted(df["network_id"]) == list(range(total))
        index = store.read_index(tmp_path / out)
        parts = sorted(p.name for p in (tmp_path / out).glob("part-*.parquet"))
        assert sorted(index["parts"]) == parts and index["complete"]
        assert index["rows"] == total and len(index["runs"]) == 4


def test_multirun_jobs_share_one_pool_of_workers(tmp_path):
    r = esnsweep_cli("-m", *[a for a in SMALL if a != "workers=1"], "workers=2", "seed=1,2",
                     cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    folders = results_in(tmp_path / "results")
    assert len(folders) == 2
    pids = [{run["pid"] for run in store.read_index(f)["runs"] if "pid" in run} for f in folders]
    assert len(pids[0]) == 2 and pids[0] == pids[1]  # the same two worker processes


def _worker_children() -> list[int]:
    """Worker processes (``esnsweep.runtime.worker``) whose parent is this process."""
    pids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            ppid = int(stat.read_text().rsplit(")", 1)[1].split()[1])
            cmd = (stat.parent / "cmdline").read_bytes()
        except (OSError, ValueError, IndexError):
            continue
        if ppid == os.getpid() and b"esnsweep.runtime.worker" in cmd:
            pids.append(int(stat.parent.name))
    return pids


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")
def test_multirun_mistake_after_the_pool_started_leaves_no_worker(tmp_path, monkeypatch):
    from esnsweep.runtime import workers

    pools, real = [], workers.acquire

    def acquire(n):
        pools.append(real(n))
        return pools[-1]

    monkeypatch.setattr(workers, "acquire", acquire)
    # The first job is composed, its two workers start, then the second job's value is
    # refused: one line, nothing written, the workers killed rather than waited for.
    args = [a for a in SMALL if a != "workers=1"]
    one_line_error(esnsweep_in_process("-m", *args, "workers=2", "esn.washout=20,-5",
                                       cwd=tmp_path), "esn.washout")
    assert [len(p.workers) for p in pools] == [2]  # started before the refusal
    assert list(tmp_path.iterdir()) == []
    assert workers._shared is None and _worker_children() == []
    # A rerun of a complete multirun starts none.
    assert esnsweep_in_process("-m", *args, "workers=1", "seed=1,2", cwd=tmp_path).returncode == 0
    pools.clear()
    r = esnsweep_in_process("-m", *args, "workers=2", "seed=1,2", cwd=tmp_path)
    assert r.returncode == 0 and "nothing to compute" in r.stdout + r.stderr, r.stderr
    assert pools == []


# -- workers=auto ----------------------------------------------------------------------------
def test_auto_workers_one_per_gpu_each_seeing_one(monkeypatch):
    from esnsweep.runtime import resources, workers

    monkeypatch.setattr(resources, "may_have_accelerator", lambda: True)
    monkeypatch.setenv("CUDA_VISIBLE_DEVICES", "2,5,7")
    cfg = config.validate(config.compose(["workers=auto"]))
    assert resources.resolve_workers(cfg) == 3
    assert workers.worker_envs(3) == [{"CUDA_VISIBLE_DEVICES": g} for g in ("2", "5", "7")]
    monkeypatch.setenv("CUDA_VISIBLE_DEVICES", "")
    monkeypatch.setattr(resources, "may_have_accelerator", lambda: False)
    assert workers.worker_envs(2) == [{}, {}]


def test_auto_workers_follow_the_cpus_this_job_may_use(monkeypatch):
    from esnsweep.runtime import resources

    monkeypatch.setattr(resources, "may_have_accelerator", lambda: False)
    cfg = config.validate(config.compose(["workers=auto"]))
    monkeypatch.delenv(resources.CPUS_ENV, raising=False)
    monkeypatch.setenv("SLURM_CPUS_PER_TASK", "1")
    assert resources.resolve_workers(cfg) == 1
    monkeypatch.delenv("SLURM_CPUS_PER_TASK")
    assert resources.resolve_workers(cfg) == min(len(os.sched_getaffinity(0)), 8)
    monkeypatch.setenv(resources.CPUS_ENV, "3")
    assert resources.resolve_workers(cfg) == 3


@pytest.mark.long(30)
@pytest.mark.parametrize("workers", ["1", "2"])
def test_multirun_ctrl_c_then_same_command_completes(tmp_path, workers):
    args = ["-m", *[a for a in FAST if not a.startswith("workers=")], f"workers={workers}",
            "grid.spectral_radius=[0.5,0.7,0.9]", "grid.feedback_range=[1e-15,1.0]",
            "grid.n_units=[8,16]", "grid.replicates=8", "chunk_size=4", "seed=1,2"]
    # Ctrl-C right after the first part: the command's own process computes it with one
    # worker, its two workers with two (their parent is the command's process).
    p = esnsweep_process(args, tmp_path, fault="INT@1" if workers == "1" else "INT@1:parent")
    _, err = p.communicate(timeout=300)
    assert p.returncode == 130, err
    assert "Resume with the same command: esnsweep -m" in err and "Traceback" not in err
    (first,) = results_in(tmp_path / "results")  # the second job never started
    assert 0 < len(pd.read_parquet(first)) < 96
    r = esnsweep_cli(*args, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    folders = results_in(tmp_path / "results")
    assert [store.read_index(f)["complete"] for f in folders] == [True, True]
    ref = [a for a in args[1:] if not a.startswith("seed=")] + ["seed=1", "output_dir=ref"]
    assert esnsweep_cli(*ref, cwd=tmp_path).returncode == 0
    seed1 = next(f for f in folders if "seed=1" in overrides_of(f).split())
    pd.testing.assert_frame_equal(esnsweep.load_results(seed1),
                                  esnsweep.load_results(tmp_path / "ref"), check_exact=True)


def test_sweep_file_without_package_header_gets_the_fix(tmp_path):
    (tmp_path / "my" / "sweep").mkdir(parents=True)
    (tmp_path / "my" / "sweep" / "mine.yaml").write_text("grid:\n  n_units: [5]\n")
    r = esnsweep_in_process("--config-dir", "my", "sweep=mine", "dry_run=true", cwd=tmp_path)
    one_line_error(r, "a sweep file starts with the line '# @package _global_'")


def test_cluster_launcher_that_cannot_submit_is_one_line(tmp_path):
    pytest.importorskip("hydra_plugins.hydra_submitit_launcher")
    import shutil

    if shutil.which("srun"):
        pytest.skip("a SLURM cluster is reachable: the jobs would be submitted")
    r = esnsweep_cli("-m", *SMALL, "hydra/launcher=submitit_slurm", "hydra.sweeper.shards=2",
                     cwd=tmp_path)
    one_line_error(r, "hydra/launcher=submitit_slurm cannot submit jobs here")
    assert list(tmp_path.iterdir()) == []


def test_version_names_esnsweep(tmp_path):
    r = esnsweep_cli("--version", cwd=tmp_path)
    assert r.returncode == 0 and r.stdout.startswith(f"esnsweep {esnsweep.__version__} (Hydra ")


@pytest.mark.parametrize("sweep", config.available_sweeps())
def test_every_sweep_has_a_dry_run(sweep, tmp_path):
    if sweep.startswith("reproduction/"):  # a suite: its jobs' plan, as a multirun
        r = esnsweep_in_process("-m", f"sweep={sweep}", "dry_run=true", cwd=tmp_path)
        assert r.returncode == 0, r.stderr
        assert "job 0: sweep=" in r.stdout and "total:" in r.stdout
        assert f"sweep {sweep}:" not in r.stdout  # the suite's lines name what runs
        # the same plan
        single = esnsweep_in_process(f"sweep={sweep}", "dry_run=true", cwd=tmp_path)
        assert single.returncode == 0, single.stderr
        assert [ln for ln in single.stdout.splitlines() if ln.startswith("job ")] == \
            [ln for ln in r.stdout.splitlines() if ln.startswith("job ")]
    else:
        r = esnsweep_in_process(f"sweep={sweep}", "dry_run=true", cwd=tmp_path)
        assert r.returncode == 0, r.stderr
        assert f"sweep {sweep}:" in r.stdout and "total:" in r.stdout
    if sweep == "series":
        # The data task's template: its grid, and what a run needs; a run without data is
        # one line, exit 2; with a benchmark source standing in, what it read.
        need = "task=series needs exactly one of task.data=PATH"
        assert f"to run it: {need}" in r.stdout
        run = esnsweep_in_process(f"sweep={sweep}", cwd=tmp_path)
        assert run.returncode == 2 and run.stderr.strip().splitlines() == [
            ln for ln in run.stderr.strip().splitlines() if need in ln]
        for multirun in ([], ["-m"]):
            r = esnsweep_in_process(*multirun, f"sweep={sweep}", "task.source=narma",
                                    "dry_run=true", cwd=tmp_path)
            assert r.returncode == 0 and "source narma: 1 series" in r.stdout, r.stderr
    assert list(tmp_path.iterdir()) == []


def test_finished_rerun_is_quick_and_overwrite_starts_afresh(tmp_path):
    args = [*[a for a in SMALL if a != "report=false"], "output_dir=out", "report_dir=rep"]
    assert esnsweep_in_process(*args, cwd=tmp_path).returncode == 0
    r = esnsweep_in_process(*args, cwd=tmp_path)
    assert r.returncode == 0 and "is complete; nothing to compute" in r.stdout
    assert "(up to date)" in r.stdout and "rendering the report" not in r.stderr
    r = esnsweep_in_process(*args, "overwrite=true", cwd=tmp_path)
    assert r.returncode == 0 and "esnsweep: 16 networks in" in r.stdout, r.stdout


@pytest.mark.long
def test_report_names_the_users_command_and_config_once(tmp_path):
    args = [*[a for a in SMALL if a not in ("report=false", "workers=1")], "workers=2",
            "output_dir=out", "report_dir=rep"]
    assert esnsweep_cli(*args, cwd=tmp_path).returncode == 0
    html = (tmp_path / "rep" / "index.html").read_text()
    assert html.count("command 1") == 1 and "command 2" not in html
    assert "workers=2" in html  # the user's command, not a worker's
    config_part = html.split("Configuration (everything that determines the results)")[1]
    assert "shard" not in config_part and "workers" not in config_part
    leftovers = list(Path(tempfile.gettempdir()).glob("esnsweep-worker-*.json"))
    assert leftovers == []


def test_study_modules_have_their_own_help(tmp_path):
    for module in ("esnsweep.studies.navigation.offline",
                   "esnsweep.studies.navigation.demonstrations"):
        r = subprocess.run([sys.executable, "-m", module, "--help"], cwd=tmp_path,
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 0 and r.stdout.startswith("usage:"), r.stderr
    assert list(tmp_path.iterdir()) == []


def test_the_flag_table_is_hydras_own():
    """``esnsweep`` moves Hydra's flags before the overrides from its own table (the product
    imports no private Hydra module); this test may, and fails when a Hydra release adds,
    drops or changes a flag, so the table follows it."""
    from hydra._internal.utils import get_args_parser

    from esnsweep.cli import main as cli

    hydra_flags = {}
    for action in get_args_parser()._actions:
        if action.option_strings:
            n = {0: 0, None: 1, "?": "?"}[action.nargs]
            hydra_flags[tuple(action.option_strings)] = (n, tuple(action.choices or ()))
    ours = {names: (n, tuple(cli.CFG_CHOICES if "--cfg" in names else cli.INFO_CHOICES
                             if "--info" in names else ()))
            for names, n in cli.HYDRA_FLAGS.items()}
    assert ours == hydra_flags
