"""esnsweep installs like a package: configs and sweeps inside the wheel, runnable anywhere."""

import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pandas as pd
import pytest

REPO = Path(__file__).resolve().parent.parent


def test_every_package_is_listed_in_pyproject():
    listed = set(tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
                 ["packages"])
    found = {".".join(p.parent.relative_to(REPO).parts)
             for root in ("esnsweep", "hydra_plugins")
             for p in (REPO / root).rglob("__init__.py") if "__pycache__" not in p.parts}
    configs = REPO / "configs"  # configs/sweep links to sweeps/
    found |= {".".join(("esnsweep._configs", *Path(d).relative_to(configs).parts))
              for d, _, files in os.walk(configs, followlinks=True)
              if any(f.endswith(".yaml") for f in files)}
    assert "esnsweep._configs.sweep.motor_primitives" in found
    assert found - listed == set(), "add these to [tool.setuptools] packages"


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """The wheel built from this checkout, installed into a fresh virtual environment that
    borrows the dependencies (not esnsweep) from this one."""
    tmp = tmp_path_factory.mktemp("wheel")
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w",
                        str(tmp / "dist"), str(REPO)], capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    (wheel,) = (tmp / "dist").glob("esnsweep-*.whl")
    venv = tmp / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", str(venv)],
                   check=True, timeout=300)
    python = venv / "bin" / "python"
    r = subprocess.run([str(python), "-m", "pip", "install", "-q", "--no-deps", str(wheel)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    return venv


def _in(venv, *args, cwd, timeout=600):
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["PATH"] = f"{venv / 'bin'}:{env['PATH']}"
    return subprocess.run(list(args), cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=timeout)


def test_wheel_ships_configs_and_sweeps(installed, tmp_path):
    r = _in(installed, str(installed / "bin" / "python"), "-c",
            "import esnsweep, esnsweep.runtime.config as c; print(esnsweep.__file__); "
            "print(c.CONFIG_DIR); print(' '.join(c.available_sweeps()))", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    module, config_dir, sweeps = r.stdout.strip().splitlines()
    assert module.startswith(str(installed)) and config_dir.startswith(str(installed))
    assert "motor_primitives/set3" in sweeps.split() and "sine/warmup" in sweeps.split()


def test_installed_app_runs_a_dry_run_and_a_sweep_anywhere(installed, tmp_path):
    exe = str(installed / "bin" / "esnsweep")
    r = _in(installed, exe, "sweep=motor_primitives/set3", "dry_run=true", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "total: 19,600 networks" in r.stdout
    # Hydra finds the sweeper plugin of the installed package by its namespace too.
    r = _in(installed, exe, "--info", "plugins", cwd=tmp_path)
    assert r.returncode == 0 and "EsnsweepSweeper" in r.stdout, r.stdout + r.stderr
    small = ["esn.washout=20", "esn.sampling=200", "esn.test=60", "task.samples_per_loop=20",
             "grid.spectral_radius=0.8", "grid.feedback_range=[0.01,1.0]", "grid.n_units=[8]",
             "grid.replicates=2", "progress=false", "workers=1"]
    r = _in(installed, exe, "-m", *small, "task.scheme=task_rel,joint_abs", cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    folders = sorted((tmp_path / "results").iterdir())
    assert len(folders) == 2 and all(len(pd.read_parquet(f)) == 4 for f in folders)
    (report,) = (tmp_path / "reports").iterdir()
    assert (report / "index.html").is_file()
