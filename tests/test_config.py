from pathlib import Path

import pytest

from esnsweep.runtime import config


def test_compose_overrides_reach_the_config(tmp_path):
    cfg = config.validate(config.compose([
        "sweep=motor_primitives/set2", "grid.n_units=[10,15]", "grid.replicates=5",
        "task.scheme=joint_abs", f"output_dir={tmp_path}"]))
    assert cfg.grid["n_units"] == [10, 15] and cfg.grid["replicates"] == 5
    assert cfg.task["scheme"] == "joint_abs" and cfg.sweep_name == "motor_primitives/set2"
    assert cfg.output_dir == tmp_path


def test_identity_ignores_where_and_how_but_not_what(tmp_path):
    a = config.validate(config.compose([f"output_dir={tmp_path}/a", "chunk_size=7"]))
    b = config.validate(config.compose([f"output_dir={tmp_path}/b", "batch_size=3"]))
    c = config.validate(config.compose([f"output_dir={tmp_path}/a", "seed=1"]))
    assert a.identity() == b.identity() != c.identity()


def test_default_output_dir_is_results_sweep_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    cfg = config.validate(config.compose(["sweep=motor_primitives/set1"]))
    assert str(cfg.output_dir) == "results/motor_primitives/set1"
    assert str(cfg.report_dir) == "reports/motor_primitives/set1"


def test_long_folder_names_end_in_a_digest(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    search = ["sweep=motor_primitives/set2", "search=optuna", "search.trials=4096",
              "search.batch=512", "search.objective=nrmse", "search.sampler=cmaes",
              "grid.replicates=1", "grid.spectral_radius={low: 0.4, high: 1.0}",
              "grid.n_units={low: 10, high: 20}",
              "grid.feedback_range={low: 1e-15, high: 1, log: true}", "task.scheme=joint_abs"]
    cfg = config.validate(config.compose(search))
    names = [cfg.output_dir.name, cfg.report_dir.name]
    assert all(len(n) <= 119 and n.startswith("set2,grid.feedback_range=") for n in names)
    digest = cfg.output_dir.name.rsplit("~", 1)[1]
    assert len(digest) == 10 and cfg.output_dir.parent == Path("results/motor_primitives")
    other = config.validate(config.compose([*search[:-1], "task.scheme=joint_rel"]))
    assert other.output_dir != cfg.output_dir  # the digest covers the whole suffix
    short = config.validate(config.compose(["grid.n_units=[12]"]))
    assert short.output_dir.name == "demo,grid.n_units=12"  # short names stay as they were


@pytest.mark.parametrize("override,fragment", [
    ("grid.spectral_radius=[0.5,-1]", "grid.spectral_radius value -1"),
    ("grid.connectivity=[1.5]", "grid.connectivity value 1.5"),
    ("grid.n_units=[0]", "grid.n_units value 0"),
    ("grid.feedback_range=[-0.1]", "grid.feedback_range value -0.1"),
    ("grid.spectral_radius=[]", "grid.spectral_radius=[] is empty"),
    ("grid.n_units=[10,10]", "duplicate values [10]"),
    ("grid.n_units=[10.5]", "not an integer"),
    ("grid.replicates=0", "grid.replicates=0"),
    ("task.scheme=jointabs", "task.scheme='jointabs' is not one of"),
    ("esn.dtype=float16", "esn.dtype='float16' is not one of"),
    ("esn.readout=lasso", "esn.readout='lasso' is not one of"),
    ("esn.test=5", "esn.test=5 is shorter than one loop"),
    ("esn.sampling=10", "esn.sampling=10 is shorter than the largest reservoir"),
    ("grid.pairing=paired", "grid.pairing='paired' is not one of"),
    ("seed=abc", "seed='abc' is not allowed"),
    ("shard=4/4", "shard='4/4'"),
    ("esn.readout=ridge", "grid.ridge value 0 with esn.readout=ridge"),
    ("grid.ridge=1e-6", "grid.ridge=[1e-06] is set but esn.readout=pinv ignores it"),
    ("esn.ridge=1e-6", "esn.ridge is now grid.ridge"),
    ("grid.leak_rate=[0]", "grid.leak_rate value 0 is out of range; allowed: numbers in (0, 1]"),
    ("grid.leak_rate=[1.5]", "grid.leak_rate value 1.5"),
    ("grid.input_bias=[-1]", "grid.input_bias value -1"),
    ("grid.design=halton", "grid.design='halton' is not one of grid, sobol, random, lhs"),
    ("grid.design=sobol", "grid.design=sobol needs grid.samples"),
    ("grid.samples=10", "grid.samples=10 is set but grid.design=grid"),
    ("grid.spectral_radius={low: 0.1, high: 1.5}",
     "grid.spectral_radius={low: 0.1, high: 1.5} is a range, which only a sampled design"),
    ("memory_budget_mb=0", "memory_budget_mb=0"),
])
def test_bad_values_have_one_line_messages(override, fragment, tmp_path):
    with pytest.raises(config.ConfigError) as e:
        config.validate(config.compose([override, f"output_dir={tmp_path}/r"]))
    assert fragment in str(e.value) and "\n" not in str(e.value)


@pytest.mark.parametrize("overrides,fragment", [
    (["grid.samples=0"], "grid.samples=0 must be an integer >= 1"),
    (["grid.samples=8", "grid.spectral_radius=0.9", "grid.feedback_range=0.01",
      "grid.n_units=20"], "grid.design=sobol has nothing to sample"),
    (["grid.samples=8", "grid.spectral_radius={low: 1.5, high: 0.1}"],
     "grid.spectral_radius range low=1.5 is not below high=0.1"),
    (["grid.samples=8", "grid.feedback_range={low: 0, high: 1, log: true}"],
     "grid.feedback_range range low=0 with log: true; allowed: low > 0"),
    (["grid.samples=8", "grid.spectral_radius={low: 0.1, hi: 1}"],
     "must be a range {low: L, high: H}"),
    (["grid.samples=8", "grid.connectivity={low: 0.1, high: 2}"],
     "grid.connectivity value 2 is out of range; allowed: numbers in (0, 1]"),
    (["grid.samples=8", "grid.n_units={low: 5.5, high: 20}"],
     "grid.n_units value 5.5 is not an integer"),
])
def test_bad_designs_have_one_line_messages(overrides, fragment, tmp_path):
    with pytest.raises(config.ConfigError) as e:
        config.validate(config.compose(["grid.design=sobol", *overrides,
                                        f"output_dir={tmp_path}/r"]))
    assert fragment in str(e.value) and "\n" not in str(e.value)


def test_unknown_key_and_sweep(tmp_path):
    with pytest.raises(config.ConfigError, match="grid.spectral_radious"):
        config.compose(["grid.spectral_radious=[0.5]"])
    with pytest.raises(config.ConfigError, match="sweep='set9' is not a sweep; available: benchmarks/henon, .*demo"):
        config.compose(["sweep=set9"])


from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

BAD_RADIUS = st.one_of(st.floats(max_value=0.0, allow_nan=False), st.just(float("nan")),
                       st.just(float("inf")))


@settings(max_examples=25, deadline=None)
@given(good=st.lists(st.floats(0.01, 2.0), min_size=0, max_size=3, unique=True), bad=BAD_RADIUS)
def test_any_bad_spectral_radius_is_named(good, bad):
    values = [*good, bad]
    with pytest.raises(config.ConfigError) as e:
        config.validate({**_base(), "grid": {**_base()["grid"], "spectral_radius": values}})
    msg = str(e.value)
    assert msg.startswith("grid.spectral_radius value") and "\n" not in msg


@settings(max_examples=25, deadline=None)
@given(c=st.one_of(st.floats(max_value=0.0, allow_nan=False), st.floats(min_value=1.0001)))
def test_any_bad_connectivity_is_named(c):
    with pytest.raises(config.ConfigError, match="grid.connectivity value"):
        config.validate({**_base(), "grid": {**_base()["grid"], "connectivity": [c]}})


_BASE = {}


def _base():
    if not _BASE:
        _BASE.update(config.plain_node(config.compose(["output_dir=/tmp/esnsweep-hyp"])))
    return _BASE
