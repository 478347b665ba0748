import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(__file__))

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)


def pytest_configure(config):
    """With pytest-xdist (the README's ``-n 2``), tests are handed out one at a time as
    workers free up (``--maxschedchunk=1`` unless given), so the long tests sorted first
    below are shared between the workers; by default the first worker takes a chunk of 50
    consecutive tests, all the long ones among them."""
    if getattr(config.option, "maxschedchunk", False) is None:
        config.option.maxschedchunk = 1


def pytest_collection_modifyitems(config, items):
    """Tests marked ``long(seconds)`` (processes for half a minute or more: the tutorials,
    shard jobs, kills; ``seconds`` as measured on 2 cores, default 20) run first, longest
    first: pytest-xdist hands tests out in this order, so the suite's workers end on short
    tests together instead of one waiting for the other's long last one."""

    def seconds(item):
        mark = item.get_closest_marker("long")
        return 0 if mark is None else (mark.args[0] if mark.args else 20)

    items.sort(key=lambda item: -seconds(item))


# Short phases keep compile and run times of the suite small; the physics is the same.
FAST = [
    "esn.washout=20",
    "esn.sampling=200",
    "esn.test=60",
    "task.samples_per_loop=20",
    "progress=false",
    "report=false",
    "workers=1",
]


def results_in(root):
    """The results folders under ``root``, sorted (without their ``.esnsweep`` records)."""
    from pathlib import Path

    return sorted(p for p in Path(root).iterdir()
                  if p.is_dir() and not p.name.endswith(".esnsweep"))


def esnsweep_process(args, cwd, fault=None, env=None, **kw):
    """``python -m esnsweep ARGS`` as a process (stdout, stderr piped, text). ``fault``:
    ESNSWEEP_FAULT (esnsweep.runtime.store), which kills or interrupts the run right after
    its n-th part: at a state the test chooses, not at a time it guesses."""
    import subprocess

    env = {**os.environ, "PYTHONUNBUFFERED": "1", **(env or {})}
    if fault:
        env["ESNSWEEP_FAULT"] = fault
    return subprocess.Popen([sys.executable, "-m", "esnsweep", *args], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def in_process(entry, *args, cwd):
    """``entry(list(args))`` (a command's ``main``) in this process, in folder ``cwd``, as a
    ``subprocess.CompletedProcess`` (returncode, stdout, stderr): the same function the
    console script calls, without the second or so a new Python process costs to start.
    For what the command decides (its plan, its one-line refusals); the tests of what a
    process does (signals, workers, its environment, warnings at start-up) start one."""
    import contextlib
    import io
    import subprocess

    out, err = io.StringIO(), io.StringIO()
    with contextlib.chdir(cwd), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = entry(list(args))
        except SystemExit as e:  # argparse's --help and refusals
            code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
    return subprocess.CompletedProcess(list(args), code, out.getvalue(), err.getvalue())


def esnsweep_in_process(*args, cwd):
    """``esnsweep ARGS`` in this process (see :func:`in_process`)."""
    from esnsweep.cli import main

    return in_process(main.main, *args, cwd=cwd)


def overrides_of(folder) -> str:
    """The overrides a results folder was made with, from its record (a long folder name
    ends in a digest instead)."""
    from esnsweep.runtime import store

    return " ".join((store.read_header(folder) or {}).get("overrides") or [])


def make_cfg(tmp_path, *overrides):
    from esnsweep.runtime import config

    return config.validate(config.compose([*FAST, f"output_dir={tmp_path}/results", *overrides]))


@pytest.fixture
def cfg_factory(tmp_path):
    return lambda *o: make_cfg(tmp_path, *o)


class ControllerNet:
    """A small random network in the shape the on-line ESN controller reads (10 units, the
    144 camera inputs, 2 wheel outputs)."""

    def __init__(self, seed):
        import numpy as np

        rng = np.random.default_rng(seed)
        self.W = rng.uniform(-0.1, 0.1, (10, 10))
        self.W_in = rng.uniform(-0.5, 0.5, (10, 144))
        self.W_fb = rng.uniform(-0.1, 0.1, (10, 2))
        self.W_out = rng.uniform(-0.5, 0.5, (2, 10))
        self.W_bias = rng.uniform(-0.2, 0.2, 10)
        self.leak_rate = 0.5
