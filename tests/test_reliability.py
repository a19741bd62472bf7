"""Reliability: bad input rejected before any compute with one actionable message, fuzzed YAML
never gives a traceback, a killed dask worker changes nothing, diverged members are counted and
fail a study loudly, and config paths cannot leave the project."""

import os
import shutil
import signal
import threading
import time
from pathlib import Path

import pandas as pd
import pytest
import yaml
from hypothesis import HealthCheck, given, settings, strategies as st

from pipeline.cli import main
from pipeline.model.params import ConfigError, load_params
from pipeline.stages.simulate import run_simulate
from pipeline.study import load_study
from tests.helpers import data_columns, quiet, read_results, store_of

REPO = Path(__file__).resolve().parents[1]
STUDY = "configs/study-tiny.yaml"


def edited(path: str, edit) -> str:
    """Write a variant of the tiny study (edit: a function of the parsed dict) and return it."""
    tree = yaml.safe_load(Path(STUDY).read_text())
    edit(tree)
    out = "configs/variant.yaml"
    Path(out).write_text(yaml.safe_dump(tree))
    return out


def set_in(keys, value):
    def edit(tree):
        node = tree
        for key in keys[:-1]:
            node = node.setdefault(key, {})
        node[keys[-1]] = value
    return edit


# Each bad study: an edit of the tiny study, the key the message must name, a phrase of the rule.
BAD_STUDIES = [
    (set_in(["simulaton"], {}), "simulaton", "unknown key"),
    (set_in(["simulation", "t_ned"], 3.0), "simulation.t_ned", "did you mean 't_end'"),
    (set_in(["simulation", "t_end"], "long"), "simulation.t_end", "valid number"),
    (set_in(["simulation", "dt"], float("nan")), "simulation.dt", "finite"),
    (set_in(["simulation", "t_end"], float("inf")), "simulation.t_end", "finite"),
    (set_in(["simulation", "dt"], -1e-4), "simulation.dt", "greater than 0"),
    (set_in(["simulation", "dt"], 1e-3), "simulation.dt", "use dt <="),
    (set_in(["simulation", "burn_in"], 5.0), "simulation.burn_in", "smaller than t_end"),
    (set_in(["sensitivity", "n"], 12), "sensitivity.n", "power of two"),
    (set_in(["sensitivity", "parameters", "operation.rpm"], {"distribution": "uniform", "low": 70, "high": 35}),
     "sensitivity.parameters.operation.rpm", "inverted bounds"),
    (set_in(["sensitivity", "parameters", "operation.rpm"], {"distribution": "gaussian", "low": 35, "high": 70}),
     "sensitivity.parameters.operation.rpm.distribution", "input should be"),
    (set_in(["sensitivity", "parameters", "operation.rpm"], {"distribution": "loguniform", "low": 0, "high": 70}),
     "sensitivity.parameters.operation.rpm", "low > 0"),
    (set_in(["sensitivity", "parameters", "operation.rpm"], {"distribution": "truncnormal", "mean": 90, "sd": 5, "low": 35, "high": 70}),
     "sensitivity.parameters.operation.rpm", "mean"),
    (set_in(["sensitivity", "parameters", "collar.lenght"], {"distribution": "uniform", "low": 12, "high": 20}),
     "sensitivity.parameters.collar.lenght", "did you mean 'collar.length'"),
    (set_in(["scenarios", "cases", "x", "medium"], "oil"), "scenarios.cases.x.medium", "unknown medium"),
    (set_in(["scenarios", "cases", "x"], {"set": {"operation.rmp": 50}}), "scenarios.cases.x.set.operation.rmp", "did you mean 'operation.rpm'"),
    (set_in(["scenarios", "replicates"], 0), "scenarios.replicates", "greater than or equal to 1"),
    (set_in(["analysis", "sobol_quantities"], ["r_maks"]), "analysis.sobol_quantities", "did you mean 'r_max'"),
    (set_in(["analysis", "confidence"], 1.5), "analysis.confidence", "less than 1"),
    (set_in(["execution", "chunk_size"], 0), "execution.chunk_size", "greater than or equal to 1"),
    (set_in(["bha"], "../outside.yaml"), "bha", "inside configs/"),
    (set_in(["bha"], "/etc/passwd"), "bha", "inside configs/"),
    (set_in(["name"], "../escape"), "name", "should match pattern"),
    (set_in(["seed"], -3), "seed", "greater than or equal to 0"),
    (set_in(["sweeps", "s"], {"role": "rpm_critical", "axis": {"parameter": "collar.length", "values": [12.0, 20.0]}}),
     "sweeps.s", "role 'rpm_critical' reproduces a study of operation.rpm, but the axis sweeps collar.length"),
    (set_in(["sweeps", "s"], {"role": "rpm_critcal", "axis": {"parameter": "operation.rpm", "values": [40.0, 50.0]}}),
     "sweeps.s", "did you mean 'rpm_critical'"),
    (lambda tree: tree["sweeps"].update({
        "a": {"role": "rotation_speed", "axis": {"parameter": "operation.rpm", "values": [40.0]}},
        "b": {"role": "rotation_speed", "axis": {"parameter": "operation.rpm", "values": [50.0]}}}),
     "<study>", "role 'rotation_speed' is given to both sweeps.a and sweeps.b"),
]


@pytest.mark.parametrize("edit, key, rule", BAD_STUDIES, ids=[f"{k}:{r}" for _, k, r in BAD_STUDIES])
def test_bad_study_rejected_before_compute(project, capsys, edit, key, rule):
    path = edited(STUDY, edit)
    assert main(["sample", "--study", path]) == 2
    err = capsys.readouterr().err
    assert path in err and key in err and rule in err, err
    assert "Traceback" not in err
    assert not Path("data").exists()  # nothing ran


def test_physically_impossible_sample_names_the_sample(project, capsys):
    """A Sobol sample outside the physical range is rejected by the core's own validation."""
    path = edited(STUDY, set_in(["sensitivity", "parameters", "stabilizer.diameter"],
                                {"distribution": "uniform", "low": 0.305, "high": 0.3125}))
    assert main(["sample", "--study", path]) == 2
    err = capsys.readouterr().err
    assert "stabilizer.diameter" in err and "sensitivity.parameters: sample" in err and "borehole.diameter" in err


def test_buckling_weight_on_bit_in_a_scenario(project, capsys):
    path = edited(STUDY, set_in(["scenarios", "cases", "heavy"], {"set": {"operation.weight_on_bit": 7e5}}))
    assert main(["sample", "--study", path]) == 2
    err = capsys.readouterr().err
    assert "operation.weight_on_bit" in err and "Euler load" in err and "heavy" in err


yaml_scalars = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=True),
                         st.text(max_size=8))
yaml_trees = st.recursive(yaml_scalars, lambda children: st.one_of(
    st.lists(children, max_size=3),
    st.dictionaries(st.sampled_from(["name", "seed", "simulation", "t_end", "dt", "collar", "length", "sensitivity",
                                     "n", "parameters", "scenarios", "cases", "x", "set", "operation.rpm", "bha"]),
                    children, max_size=4)), max_leaves=12)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(tree=yaml_trees, raw=st.text(max_size=40))
def test_fuzzed_yaml_loads_or_fails_cleanly(project, tree, raw):
    """Random YAML (structured and raw text) either loads or raises ConfigError, nothing else."""
    for text in (yaml.safe_dump(tree), raw):
        Path("configs/fuzz.yaml").write_text(text)
        for load in (load_study, load_params):
            try:
                load("configs/fuzz.yaml")
            except ConfigError:
                pass


def test_yaml_is_loaded_safely(project, capsys):
    Path("configs/evil.yaml").write_text("name: !!python/object/apply:os.system ['echo pwned']\nseed: 1\n")
    assert main(["sample", "--study", "configs/evil.yaml"]) == 2
    assert "not valid YAML" in capsys.readouterr().err


def test_killed_worker_changes_nothing(project):
    """SIGKILL one LocalCluster worker process mid-study, after it finished a chunk the client
    has not gathered yet: dask recomputes what it lost elsewhere and the results equal those of
    an undisturbed run. (No second client in this process: bha simulate is the only one.)"""
    from dask.distributed import LocalCluster

    path = edited(STUDY, lambda tree: (tree["simulation"].update(t_end=20.0), tree["execution"].update(chunk_size=8)))
    assert main(["sample", "--study", path]) == 0
    study = load_study(path)
    results_dir = store_of(path).results_dir
    run_simulate(study, path, scheduler="threads", progress=False, log=quiet)
    reference = data_columns(read_results(path))
    shutil.rmtree(results_dir)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        victim = sorted(nanny.process.process.pid for nanny in cluster.workers.values())[0]

        def kill_when_busy():
            deadline = time.time() + 60
            while time.time() < deadline and len(list(results_dir.glob("part-*.parquet"))) < 1:
                time.sleep(0.05)
            os.kill(victim, signal.SIGKILL)

        killer = threading.Thread(target=kill_when_busy)
        killer.start()
        run_simulate(study, path, scheduler=cluster.scheduler_address, progress=False, log=quiet)
        killer.join()
    with pytest.raises(ProcessLookupError):  # it really died
        os.kill(victim, 0)
    assert data_columns(read_results(path)).equals(reference)


def test_diverged_members_are_counted_and_fail_the_study_loudly(project, capsys):
    """With a penetration bound below any real impact, every member that touches the wall
    fails: the failures table counts them by status and time, and analyze exits 1."""
    path = edited(STUDY, lambda tree: tree["simulation"].update(max_penetration=1e-9))
    for stage in ("sample", "simulate"):
        assert main([stage, "--study", path] + (["--no-progress"] if stage == "simulate" else [])) == 0
    results = read_results(path)
    failed = results[results.status != "ok"]
    assert len(failed) > 0 and (failed.status == "penetration").all()
    assert failed.failure_time.notna().all() and (failed.failure_time <= 3.0).all()
    assert main(["analyze", "--study", path]) == 1
    err = capsys.readouterr().err
    assert "failed" in err and "max_failed_fraction" in err
    failures = pd.read_parquet("data/tiny/analysis/failures.parquet")
    assert failures.penetration.sum() == len(failed)
