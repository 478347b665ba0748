"""Crash-safe parts, resume, corruption, identity, provenance, readers without esnsweep."""

import json
import os
import platform
import signal
import time

import pandas as pd
import pyarrow.parquet as pq
import pytest
from conftest import FAST, esnsweep_in_process, esnsweep_process

import esnsweep
from esnsweep.runtime import store, sweep


def assert_same(a, b):
    """Bit for bit: determinism is exact, not approximate."""
    pd.testing.assert_frame_equal(a, b, check_exact=True)

SMALL = ("grid.spectral_radius=[0.6,0.9]", "grid.feedback_range=[1e-15,0.05]",
         "grid.n_units=[6,10,18]", "grid.replicates=3")


def _sorted(df):
    return df.sort_values("network_id").reset_index(drop=True)


def test_roundtrip_and_provenance(cfg_factory):
    cfg = cfg_factory(*SMALL, "chunk_size=5")
    summary = sweep.run(cfg, log=lambda *_: None)
    assert summary["computed"] == 36
    df = esnsweep.load_results(cfg.output_dir)
    assert list(df["network_id"]) == list(range(36))
    for col in ("spectral_radius", "connectivity", "feedback_range", "n_units", "replicate",
                "scheme", "nrmse", "train_nrmse", "status", "seed", "rng_stream"):
        assert col in df.columns
    # Any parquet reader sees the same rows (hidden _sweep.json/_index are skipped).
    assert_same(_sorted(pd.read_parquet(cfg.output_dir)), df)
    meta = json.loads(pq.read_schema(next(cfg.output_dir.glob("part-*.parquet"))).metadata[b"esnsweep"])
    assert meta["config"]["grid"]["n_units"] == [6, 10, 18] and meta["versions"]["jax"]
    assert meta["device"]["backend"] == "cpu"
    index = store.read_index(cfg.output_dir)
    assert index["complete"] and sum(p["rows"] for p in index["parts"].values()) == 36


def test_chunk_size_and_resume_give_identical_rows(cfg_factory, tmp_path):
    full = cfg_factory(*SMALL, "chunk_size=100")
    sweep.run(full, log=lambda *_: None)
    ref = esnsweep.load_results(full.output_dir)
    other = cfg_factory(*SMALL, "chunk_size=4", "batch_size=3", f"output_dir={tmp_path}/b")
    sweep.run(other, log=lambda *_: None)
    assert_same(esnsweep.load_results(other.output_dir), ref)
    # Remove some parts (as if the run had died), then resume: only those are recomputed.
    parts = sorted(other.output_dir.glob("part-*.parquet"))
    for p in parts[::3]:
        p.unlink()
    s = sweep.run(other, log=lambda *_: None)
    assert 0 < s["computed"] < 36
    assert_same(esnsweep.load_results(other.output_dir), ref)


def test_corrupt_part_is_detected_and_recomputed(cfg_factory):
    cfg = cfg_factory(*SMALL, "chunk_size=6")
    sweep.run(cfg, log=lambda *_: None)
    ref = esnsweep.load_results(cfg.output_dir)
    victim = sorted(cfg.output_dir.glob("part-*.parquet"))[1]
    data = victim.read_bytes()
    victim.write_bytes(data[: len(data) // 2])  # truncated, as by a killed copy
    messages = []
    s = sweep.run(cfg, log=messages.append)
    assert any(victim.name in m and "corrupt" in m for m in messages)
    assert s["computed"] == 6
    assert_same(esnsweep.load_results(cfg.output_dir), ref)


def test_disk_full_leaves_completed_parts(cfg_factory, monkeypatch):
    cfg = cfg_factory(*SMALL, "chunk_size=6")
    real = pq.write_table
    calls = {"n": 0}

    def failing(table, where, **kw):
        calls["n"] += 1
        if calls["n"] == 3:
            raise OSError(28, "No space left on device")
        return real(table, where, **kw)

    monkeypatch.setattr(store.pq, "write_table", failing)
    with pytest.raises(store.StoreError, match="disk full; completed parts are intact"):
        sweep.run(cfg, log=lambda *_: None)
    names = sorted(p.name for p in cfg.output_dir.iterdir())
    assert len([n for n in names if n.endswith(".parquet")]) == 2
    assert not [n for n in names if n.startswith(".tmp")]
    assert len(pd.read_parquet(cfg.output_dir)) == 12
    monkeypatch.setattr(store.pq, "write_table", real)
    assert sweep.run(cfg, log=lambda *_: None)["computed"] == 24


_cli = esnsweep_process


# 216 networks in 27 parts: long enough that a signal after the first parts lands mid-run.
KILL_ARGS = [*FAST, "grid.spectral_radius=[0.5,0.7,0.9]", "grid.feedback_range=[1e-15,0.05,1.0]",
             "grid.n_units=[8,16]", "grid.replicates=12", "chunk_size=8", "batch_size=8"]


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    d = tmp_path_factory.mktemp("ref")
    p = _cli([*KILL_ARGS, "output_dir=ref"], d)
    p.communicate(timeout=300)
    assert p.returncode == 0
    return esnsweep.load_results(d / "ref")


@pytest.mark.long
@pytest.mark.parametrize("after_parts", [1, 5])
def test_sigkill_then_resume_equals_uninterrupted(uninterrupted, tmp_path, after_parts):
    p = _cli([*KILL_ARGS, "output_dir=out"], tmp_path, fault=f"KILL@{after_parts}")
    p.communicate(timeout=300)
    assert p.returncode == -signal.SIGKILL
    # Killed right after its part `after_parts` (8 networks each): exactly those are there.
    assert len(pd.read_parquet(tmp_path / "out")) == 8 * after_parts < len(uninterrupted)
    r = _cli([*KILL_ARGS, "output_dir=out"], tmp_path)
    _, err = r.communicate(timeout=300)
    assert r.returncode == 0, err
    assert_same(esnsweep.load_results(tmp_path / "out"), uninterrupted)
    assert not [f for f in os.listdir(tmp_path / "out") if not f.startswith("part-")]


@pytest.mark.long
@pytest.mark.parametrize("workers", ["1", "2"])
def test_sigint_stops_after_chunk_and_says_how_to_resume(uninterrupted, tmp_path, workers):
    args = [*[a for a in KILL_ARGS if not a.startswith("workers=")], f"workers={workers}"]
    # Ctrl-C reaches the command's own process: itself with one process, the parent of the
    # two workers with two.
    fault = "INT@1" if workers == "1" else "INT@1:parent"
    p = _cli([*args, "output_dir=out"], tmp_path, fault=fault)
    _, err = p.communicate(timeout=300)
    assert p.returncode == 130, err
    assert "Traceback" not in err and "Error executing job" not in err
    assert "Resume with the same command" in err
    done = len(pd.read_parquet(tmp_path / "out"))
    # Each process stops after the chunk it is computing: one part alone, one or two each
    # with two workers.
    assert (done == 8) if workers == "1" else (8 <= done <= 32), done
    r = _cli([*args, "output_dir=out"], tmp_path)
    r.communicate(timeout=300)
    assert_same(esnsweep.load_results(tmp_path / "out"), uninterrupted)


def test_two_shard_processes_equal_one_process(uninterrupted, tmp_path):
    procs = [_cli([*KILL_ARGS, "output_dir=out", f"shard={i}/2"], tmp_path) for i in range(2)]
    for p in procs:
        _, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
    assert_same(esnsweep.load_results(tmp_path / "out"), uninterrupted)
    index = store.read_index(tmp_path / "out")
    assert index["complete"] and len(index["runs"]) == 2


def _processes_of(parent_pid: int) -> list[int]:
    """The live processes started as workers of ``parent_pid`` (their environment names it):
    only those this test's command started, whatever else runs on the machine."""
    mine = f"ESNSWEEP_PARENT_PID={parent_pid}".encode()
    found = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/environ", "rb") as f:
                if mine in f.read().split(b"\0"):
                    with open(f"/proc/{d}/stat") as st:
                        if st.read().split(") ")[-1].split()[0] != "Z":
                            found.append(int(d))
        except OSError:
            continue
    return found


@pytest.mark.long
def test_workers_give_identical_rows_and_die_with_parent(uninterrupted, tmp_path):
    args = [a for a in KILL_ARGS if not a.startswith("workers=")]
    p = _cli([*args, "output_dir=out", "workers=2"], tmp_path, fault="KILL@1:parent")
    p.communicate(timeout=300)
    assert p.returncode == -signal.SIGKILL
    deadline = time.time() + 30
    while _processes_of(p.pid) and time.time() < deadline:
        time.sleep(0.1)
    assert _processes_of(p.pid) == []  # the workers saw their parent die and left
    r = _cli([*args, "output_dir=out", "workers=2"], tmp_path)
    _, err = r.communicate(timeout=300)
    assert r.returncode == 0, err
    assert_same(esnsweep.load_results(tmp_path / "out"), uninterrupted)


def _every_reader(folder) -> dict[str, tuple[int, int]]:
    """(rows, distinct network ids) of a folder as each dataset reader reads it, with its
    plain call on the folder itself."""
    pl = pytest.importorskip("polars")
    duckdb = pytest.importorskip("duckdb")
    f = str(folder)

    def duck(source):
        return tuple(duckdb.sql(f"select count(*), count(distinct network_id) from {source}")
                     .fetchall()[0])

    pdf, pat, pol = pd.read_parquet(folder), pq.read_table(folder), pl.read_parquet(folder)
    return {
        "pandas": (len(pdf), pdf["network_id"].nunique()),
        "pyarrow": (pat.num_rows, len(set(pat.column("network_id").to_pylist()))),
        "polars": (pol.height, pol["network_id"].n_unique()),
        "duckdb **": duck(f"read_parquet('{f}/**/*.parquet')"),
        "duckdb ** union_by_name": duck(f"read_parquet('{f}/**/*.parquet', union_by_name=true)"),
        "duckdb *": duck(f"read_parquet('{f}/*.parquet')"),
    }


@pytest.mark.long(35)
def test_every_reader_sees_one_row_per_network(tmp_path):
    """A folder that was resumed and reported on, and a search's folder: each holds only
    its parts, so every reader's plain call gives one row per network. (The runs are in
    this process: their subject is the folder they leave.)"""
    grid = [*KILL_ARGS[:-2], "grid.replicates=2", "chunk_size=8", "output_dir=grid",
            "report=true", "report_dir=rep"]
    r = esnsweep_in_process(*grid, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    sorted((tmp_path / "grid").glob("part-*.parquet"))[1].unlink()  # a run that died
    r = esnsweep_in_process(*grid, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    search = [*FAST, "search=optuna", "search.trials=8", "search.batch=4",
              "grid.replicates=2", "grid.spectral_radius={low: 0.5, high: 1.0}",
              "output_dir=search", "report=true", "report_dir=srep"]
    r = esnsweep_in_process(*search, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    for folder, total in (("grid", 36), ("search", 16)):
        names = [p.name for p in (tmp_path / folder).iterdir()]
        assert all(n.startswith("part-") and n.endswith(".parquet") for n in names), names
        seen = _every_reader(tmp_path / folder)
        assert set(seen.values()) == {(total, total)}, seen
    record = store.record_dir(tmp_path / "search")
    assert (record / store.SEARCH_STORAGE).is_file() and (record / "sweep.json").is_file()
    assert list((store.record_dir(tmp_path / "grid") / "cache").glob("*.parquet"))


def test_a_folder_of_the_earlier_layout_is_read_then_migrated(tmp_path):
    args = [*KILL_ARGS[:-2], "grid.replicates=2", "chunk_size=8", "output_dir=old"]
    r = _cli(args, tmp_path)
    assert r.wait(300) == 0, r.stderr.read()
    ref = esnsweep.load_results(tmp_path / "old")
    folder, record = tmp_path / "old", store.record_dir(tmp_path / "old")
    # The layout before: header, index and Hydra's record inside the results folder.
    os.replace(record / "sweep.json", folder / "_sweep.json")
    os.replace(record / "index", folder / "_index")
    os.replace(record / ".hydra", folder / ".hydra")
    import shutil

    shutil.rmtree(record)
    assert store.read_index(folder)["complete"]  # read as it is
    assert_same(esnsweep.load_results(folder), ref)
    r = _cli(args, tmp_path)
    out, err = r.communicate(timeout=300)
    assert r.returncode == 0, err
    assert "moved _sweep.json, _index, .hydra into" in out + err
    assert "nothing to compute" in out + err
    assert [p.suffix for p in folder.iterdir()] == [".parquet"] * len(list(folder.iterdir()))
    assert (record / "sweep.json").is_file() and (record / ".hydra-before-migration").is_dir()
    assert set(_every_reader(folder).values()) == {(36, 36)}
    assert_same(esnsweep.load_results(folder), ref)


def test_a_shard_reads_only_the_files_that_may_hold_its_networks(tmp_path):
    """Part and index names carry their writer's shard: shard i/n's scan opens only the
    files whose ids (j mod m) can meet its own (i mod n), so a 1,000-shard folder does not
    cost every job all the earlier jobs' parts; the whole sweep's scan still checks all."""
    for m in (1, 2, 3, 4, 6):
        for j in range(m):
            name = store.part_name(j, 100 + j, (j, m))
            for n in (1, 2, 4, 5, 6):
                for i in range(n):
                    meet = any(x % n == i for x in range(j, 200, m))
                    assert store.may_hold(name, (i, n)) == meet, (name, i, n)
    folder = tmp_path / "r"
    header = {"sweep_name": "t", "total_networks": 40}
    for j in range(4):
        w = store.ResultStore.open(folder, "abc", header, log=lambda *a: None, shard=(j, 4))
        for start in (0, 20):
            ids = list(range(start + j, start + 20, 4))
            w.write_part(pd.DataFrame({"network_id": ids, "x": [0.5] * len(ids)}), {})
    names = sorted(p.name for p in folder.iterdir())
    assert len(names) == 8 and all(n.endswith(f"-s{int(n.split('-s')[1][0])}of4.parquet")
                                   for n in names)
    index = store.record_dir(folder) / store.INDEX_DIR
    assert sorted(store.shard_of(p.name) for p in index.iterdir()) == [(j, 4) for j in range(4)]
    victim = next(p for p in folder.iterdir() if "-s2of4" in p.name)
    victim.write_bytes(b"truncated")
    scan = store.ResultStore(folder, "abc", header, (1, 4)).scan(log=lambda *a: None)
    assert sorted(scan) == sorted(n for n in names if "-s1of4" in n)
    assert {i % 4 for ids in scan.values() for i in ids} == {1}
    assert victim.exists()  # not its shard's: not even opened
    said = []
    whole = store.ResultStore(folder, "abc", header).scan(log=said.append)
    assert len(whole) == 7 and not victim.exists() and "corrupt" in said[0]
    halves = store.ResultStore(folder, "abc", header, (0, 2)).scan(log=lambda *a: None)
    # Shard 0/2 is shards 0/4 and 2/4: both parts of the one, the untouched part of the other.
    assert len(halves) == 3 and {i % 4 for ids in halves.values() for i in ids} == {0, 2}


def test_parts_of_another_kind_of_cpu_are_detected(tmp_path, monkeypatch):
    """Each writer records the kind of CPU XLA compiled for; a writer on another kind says
    so in one line, and the index lists both kinds (a mixed cluster is seen, not mixed
    silently)."""
    from esnsweep.runtime import provenance

    monkeypatch.setenv("XLA_FLAGS", "--xla_cpu_max_isa=SSE4_2")
    assert provenance.cpu_kind() in ("x86_64-SSE4_2", platform.machine())
    folder, header = tmp_path / "r", {"sweep_name": "t", "total_networks": 4}
    for kind, ids in (("x86_64-AVX2", [0, 1]), ("x86_64-AVX512", [2, 3])):
        said = []
        w = store.ResultStore.open(folder, "abc", header, log=said.append, compute_kind=kind)
        w.scan(log=said.append)
        w.write_part(pd.DataFrame({"network_id": ids, "x": [0.5, 0.5]}), {})
    assert len(said) == 1 and "x86_64-AVX2" in said[0] and "x86_64-AVX512" in said[0]
    assert store.read_index(folder)["compute_kinds"] == ["x86_64-AVX2", "x86_64-AVX512"]
    quiet = []
    store.ResultStore.open(folder, "abc", header, compute_kind=None).scan(log=quiet.append)
    assert quiet == []


def test_a_small_rehearsal_of_killed_shard_jobs_then_their_commands_loses_nothing(tmp_path):
    """benchmarks/scale.py in small: 12 shard jobs into one folder, two of them killed right
    after a part (their first, their third), the others run in this process; then the
    killed jobs' same commands, and the unsharded command: every network exactly once."""
    args = [*FAST, "grid.n_units=[4]", "grid.spectral_radius=[0.5,0.7,0.9]",
            "grid.feedback_range=[1e-15,0.05]", "grid.replicates=16", "chunk_size=2",
            "output_dir=out"]
    fired = store.record_dir(tmp_path / "out") / store.TMP_DIR / "fault-fired"
    for i in range(12):
        if i in (3, 7):
            p = esnsweep_process([*args, f"shard={i}/12"], tmp_path,
                                 fault="KILL@1" if i == 3 else "KILL@3")
            p.communicate(timeout=300)
            assert p.returncode == -signal.SIGKILL
            fired.unlink()  # the fault fires once per folder: arm it for the next job
        else:
            r = esnsweep_in_process(*args, f"shard={i}/12", cwd=tmp_path)
            assert r.returncode == 0, r.stderr
    have = sorted(esnsweep.load_results(tmp_path / "out")["network_id"])
    assert have == sorted(set(range(96)) - {i for i in range(96) if i % 12 in (3, 7)}
                          | {3, 15, 7, 19, 31, 43, 55, 67})  # the parts before the kills
    for i in (3, 7):
        r = esnsweep_in_process(*args, f"shard={i}/12", cwd=tmp_path)
        assert r.returncode == 0 and "resuming" in r.stdout + r.stderr, r.stderr
    r = esnsweep_in_process(*args, cwd=tmp_path)
    assert r.returncode == 0 and "nothing to compute" in r.stdout + r.stderr, r.stderr
    df = esnsweep.load_results(tmp_path / "out")
    assert list(df["network_id"]) == list(range(96))
    index = store.read_index(tmp_path / "out")
    assert index["complete"] and index["rows"] == 96 and len(index["parts"]) == 48
