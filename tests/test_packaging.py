"""esnsweep installs like a package: configs and sweeps inside the wheel, runnable anywhere."""

import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pandas as pd
import pytest
from conftest import results_in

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


def _borrowed_site_dirs() -> list[str]:
    """This interpreter's package folders (a virtual environment's or the system's), for the
    test environment to borrow the dependencies from. ``venv --system-site-packages`` would
    see the base interpreter's instead, which inside a venv lack them."""
    import site
    import sysconfig

    dirs = [sysconfig.get_paths()[k] for k in ("purelib", "platlib")]
    dirs += list(site.getsitepackages())
    if site.ENABLE_USER_SITE:
        dirs.append(site.getusersitepackages())
    return list(dict.fromkeys(d for d in dirs if os.path.isdir(d)))


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """The wheel built from this checkout, installed into a fresh virtual environment that
    borrows the dependencies (not esnsweep) from the one running the tests: a ``.pth`` file
    lists its package folders, whose own ``.pth`` files (an editable esnsweep's finder among
    them) are not processed, so only the wheel's esnsweep is importable."""
    tmp = tmp_path_factory.mktemp("wheel")
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w",
                        str(tmp / "dist"), str(REPO)], capture_output=True, text=True,
                       timeout=600, cwd=tmp)
    assert r.returncode == 0, r.stdout + r.stderr
    (wheel,) = (tmp / "dist").glob("esnsweep-*.whl")
    venv = tmp / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=300)
    python = venv / "bin" / "python"
    purelib = subprocess.run([str(python), "-c", "import sysconfig; "
                              "print(sysconfig.get_paths()['purelib'])"],
                             capture_output=True, text=True, check=True).stdout.strip()
    (Path(purelib) / "borrowed.pth").write_text("\n".join(_borrowed_site_dirs()) + "\n")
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
    folders = results_in(tmp_path / "results")
    assert len(folders) == 2 and all(len(pd.read_parquet(f)) == 4 for f in folders)
    (report,) = (tmp_path / "reports").iterdir()
    assert (report / "index.html").is_file()
