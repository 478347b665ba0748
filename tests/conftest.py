import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(__file__))

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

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


def make_cfg(tmp_path, *overrides):
    from esnsweep.runtime import config

    return config.validate(config.compose([*FAST, f"output_dir={tmp_path}/results", *overrides]))


@pytest.fixture
def cfg_factory(tmp_path):
    return lambda *o: make_cfg(tmp_path, *o)
