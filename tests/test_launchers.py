"""Shard jobs through Hydra's launchers (the extras [slurm] and [ray]): submitit's local
executor (the same code path as its SLURM job arrays) and a Ray cluster started here.
Every launcher's rows equal one process's, bit for bit."""

import os
import shutil
import tempfile
import secrets
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
from conftest import FAST, esnsweep_process, results_in

import esnsweep

ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}
ARGS = [*FAST, "grid.spectral_radius=[0.5,0.7,0.9]", "grid.feedback_range=[1e-15,0.05,1.0]",
        "grid.n_units=[8,16]", "grid.replicates=4", "chunk_size=6"]


def _run(args, cwd, timeout=600):
    return subprocess.run([sys.executable, "-m", "esnsweep", *args], cwd=cwd, env=ENV,
                          capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def one_process(tmp_path_factory):
    d = tmp_path_factory.mktemp("one")
    r = _run([*ARGS, "workers=1", "output_dir=ref"], d)
    assert r.returncode == 0, r.stderr
    return esnsweep.load_results(d / "ref")


@pytest.mark.long(30)
def test_submitit_local_three_shards_equal_one_process(one_process, tmp_path):
    pytest.importorskip("hydra_plugins.hydra_submitit_launcher")
    r = _run(["-m", *ARGS, "hydra/launcher=submitit_local", "hydra.sweeper.shards=3",
              "output_dir=out", "hydra.sweep.dir=mr"], tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "3 shard job(s) (submitit_local launcher)" in r.stdout + r.stderr
    pd.testing.assert_frame_equal(esnsweep.load_results(tmp_path / "out"), one_process,
                                  check_exact=True)
    assert len(list((tmp_path / "mr" / ".submitit").iterdir())) >= 3  # one job each
    runs = esnsweep.runtime.store.read_index(tmp_path / "out")["runs"]
    assert sorted(r["shard"] for r in runs) == ["0/3", "1/3", "2/3"]
    total = len(one_process)
    assert f"{total:,} networks computed in" in r.stdout and "by 3 shard jobs" in r.stdout
    # The same command on the finished folder: the shard jobs computed nothing, and say so.
    r = _run(["-m", *ARGS, "hydra/launcher=submitit_local", "hydra.sweeper.shards=3",
              "output_dir=out", "hydra.sweep.dir=mr2"], tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"is complete ({total:,} networks); nothing to compute (3 shard jobs)" in r.stdout
    assert "networks computed" not in r.stdout


@pytest.mark.long(35)
def test_submitit_shard_killed_then_same_command_completes(one_process, tmp_path):
    pytest.importorskip("hydra_plugins.hydra_submitit_launcher")
    # The first shard job to write its first part is killed right after it (the others go on).
    # The default folder (its name holds , and =) reaches the shard jobs intact.
    args = ["-m", *[a for a in ARGS if not a.startswith("chunk_size")], "chunk_size=2",
            "hydra/launcher=submitit_local", "hydra.sweeper.shards=3", "hydra.sweep.dir=mr"]
    p = esnsweep_process(args, tmp_path, fault="KILL@1")
    out, err = p.communicate(timeout=600)
    assert p.returncode == 1, out + err
    assert "failed" in err and "run the same command again" in err
    assert "_log.err" in err or ".submitit" in err  # the failed shard's log is named
    (out,) = results_in(tmp_path / "results")
    assert "," in out.name and "grid.n_units=8_16" in out.name
    assert len(pd.read_parquet(out)) < len(one_process)  # it was interrupted
    r = _run(args, tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    pd.testing.assert_frame_equal(esnsweep.load_results(out), one_process, check_exact=True)


@pytest.mark.long(35)
def test_ray_cluster_two_shards_equal_one_process(one_process, tmp_path):
    pytest.importorskip("hydra_plugins.hydra_ray_launcher")
    ray_dir = Path(tempfile.mkdtemp(prefix="ray-", dir="/tmp"))  # AF_UNIX paths are short
    # Ray >= 2.61 requires token authentication for every cluster: a fresh token for this one.
    env = {**ENV, "RAY_USAGE_STATS_ENABLED": "0", "RAY_AUTH_MODE": "token",
           "RAY_AUTH_TOKEN": secrets.token_hex(16)}
    start = subprocess.run(["ray", "start", "--head", "--num-cpus=2", "--include-dashboard=false",
                            f"--temp-dir={ray_dir}", "--disable-usage-stats"],
                           capture_output=True, text=True, env=env, timeout=180)
    assert start.returncode == 0, start.stdout + start.stderr
    try:
        r = subprocess.run([sys.executable, "-m", "esnsweep", "-m", *ARGS, "hydra/launcher=ray",
                            "hydra.launcher.ray.init.address=auto", "hydra.sweeper.shards=2",
                            "output_dir=out"], cwd=tmp_path, env=env, capture_output=True,
                           text=True, timeout=600)
        assert r.returncode == 0, r.stdout + r.stderr
    finally:
        subprocess.run(["ray", "stop", "--force"], capture_output=True, env=env, timeout=120)
        shutil.rmtree(ray_dir, ignore_errors=True)
    assert "2 shard job(s) (ray launcher)" in r.stdout + r.stderr
    pd.testing.assert_frame_equal(esnsweep.load_results(tmp_path / "out"), one_process,
                                  check_exact=True)


def _listening(pid: int) -> set[tuple[str, int]]:
    """(address, port) of every listening TCP socket in the network namespace of ``pid``."""
    import ipaddress

    out = set()
    for name, width in (("tcp", 8), ("tcp6", 32)):
        try:
            lines = Path(f"/proc/{pid}/net/{name}").read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            local, state = line.split()[1], line.split()[3]
            if state != "0A":  # LISTEN
                continue
            addr, port = local.split(":")
            raw = bytes.fromhex(addr)
            # /proc prints each 32-bit word in host (little-endian) order
            raw = b"".join(raw[i:i + 4][::-1] for i in range(0, len(raw), 4))
            out.add((str(ipaddress.ip_address(raw)), int(port, 16)))
    return out


def _loopback(address: str) -> bool:
    import ipaddress

    ip = ipaddress.ip_address(address)
    return ip.is_loopback or (ip.version == 6 and ip.ipv4_mapped is not None
                              and ip.ipv4_mapped.is_loopback)


@pytest.mark.long(55)
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="network namespaces: Linux")
def test_local_ray_cluster_listens_on_loopback_only(one_process, tmp_path):
    """The README's local Ray run: every socket its cluster listens on is on loopback (the
    multirun process and its cluster move into a network namespace of their own), no token
    is written to the home folder, and the rows equal one process's."""
    pytest.importorskip("hydra_plugins.hydra_ray_launcher")
    home = tmp_path / "home"
    home.mkdir()
    env = {**ENV, "HOME": str(home), "RAY_USAGE_STATS_ENABLED": "0"}
    env.pop("RAY_AUTH_TOKEN", None)
    p = subprocess.Popen([sys.executable, "-m", "esnsweep", "-m", *ARGS, "hydra/launcher=ray",
                          "hydra.sweeper.shards=2", "output_dir=out"], cwd=tmp_path, env=env,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    own = os.readlink("/proc/self/ns/net")
    seen: set = set()
    isolated = False
    while p.poll() is None:
        try:
            theirs = os.readlink(f"/proc/{p.pid}/ns/net")
        except OSError:
            break
        if theirs != own:
            isolated = True
            seen |= _listening(p.pid)
        time.sleep(0.1)
    out, err = p.communicate(timeout=600)
    assert p.returncode == 0, out + err
    assert isolated, "the multirun process never left this network namespace"
    assert len(seen) >= 3, seen  # the GCS, the raylet and workers were seen listening
    assert all(_loopback(a) for a, _ in seen), sorted(seen)
    assert not (home / ".ray" / "auth_token").exists()
    pd.testing.assert_frame_equal(esnsweep.load_results(tmp_path / "out"), one_process,
                                  check_exact=True)
