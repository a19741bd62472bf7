"""The design of every study is the same bytes on every CPU.

numpy runs ``exp`` and ``log`` on vector code chosen for the CPU at import, and the last bits of
its results differ between those code paths; a design drawn through them (the log-uniform and
truncated-normal inputs of a Sobol design) came out as other bytes on another machine, and every
later number of the study with it. The design's transforms now run in mpmath's integer
arithmetic (:mod:`pipeline.study.sampling`), which has no such path.

The tests draw the five designs of ``dvc.yaml`` in a scratch project as ``bha sample`` does and
compare each file's MD5 with the one ``dvc.lock`` records, once as numpy dispatches on this CPU
and once with its AVX-512 code switched off (``NPY_DISABLE_CPU_FEATURES``, numpy >= 2.4: an
AVX-512 machine then runs the AVX2 code another machine would). The last test shows that the
switch reaches numpy's ``exp`` here, so the comparison under it is not vacuous.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
import yaml
from scipy import stats

from pipeline.study.sampling import log_uniform_quantile, truncated_normal_quantile
from tests.helpers import REPO

#: numpy 2.4's switch that makes an AVX-512 machine dispatch as an AVX2 one would.
AVX512_OFF = {"NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR"}

#: Draws every design of dvc.yaml's studies in the current directory (a scratch project) and
#: prints {study file: MD5 of its design.parquet}.
DRAW_DESIGNS = """
import hashlib, json, sys
from pipeline.stages.sample import run_sample
from pipeline.study.load import load_study
digests = {}
for study_file in sys.argv[1:]:
    store, _ = run_sample(load_study(study_file), study_file, log=lambda *a, **k: None)
    digests[study_file] = hashlib.md5(store.layout.design_path.read_bytes()).hexdigest()
print(json.dumps(digests))
"""


def committed_design_digests() -> dict[str, str]:
    """{study file: the MD5 of its design.parquet} as dvc.lock records them (the sample stages)."""
    lock = yaml.safe_load((REPO / "dvc.lock").read_text())
    digests = {}
    for name, stage in lock["stages"].items():
        if name.startswith("sample@"):
            study_file = stage["cmd"].split("--study ")[1].split()[0]
            (out,) = stage["outs"]
            digests[study_file] = out["md5"]
    return digests


def drawn_design_digests(root, environment: dict[str, str]) -> dict[str, str]:
    """Draw every committed study's design in the scratch project ``root`` under ``environment``."""
    studies = sorted(committed_design_digests())
    for study_file in studies + ["configs/bha.yaml"]:
        (root / study_file).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(REPO / study_file, root / study_file)
    done = subprocess.run([sys.executable, "-c", DRAW_DESIGNS, *studies], cwd=root, capture_output=True,
                          text=True, env={**os.environ, **environment}, timeout=300)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.splitlines()[-1])


@pytest.mark.parametrize("dispatch", [{}, AVX512_OFF], ids=["this-cpu", "avx512-off"])
def test_every_design_is_the_committed_bytes(tmp_path, dispatch):
    committed = committed_design_digests()
    assert len(committed) == 5  # the five studies of dvc.yaml
    assert drawn_design_digests(tmp_path, dispatch) == committed


def test_the_comparison_refuses_a_design_one_ulp_away(tmp_path, monkeypatch):
    """The quick design drawn in this process is the committed bytes; with one log-uniform value
    moved by one ulp (what another CPU's exp did), the comparison refuses it."""
    from pipeline.stages.sample import run_sample
    from pipeline.study import sampling
    from pipeline.study.load import load_study

    study_file = "configs/study-quick.yaml"
    committed = committed_design_digests()[study_file]
    for path in (study_file, "configs/bha.yaml"):
        (tmp_path / path).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(REPO / path, tmp_path / path)
    monkeypatch.chdir(tmp_path)

    def draw() -> str:
        store, _ = run_sample(load_study(study_file), study_file, log=lambda *a, **k: None)
        return hashlib.md5(store.layout.design_path.read_bytes()).hexdigest()

    assert draw() == committed
    exact = sampling.log_uniform_quantile

    def one_ulp_up(unit, low, high):
        values = exact(unit, low, high)
        values[0] = np.nextafter(values[0], np.inf)
        return values

    monkeypatch.setattr(sampling, "log_uniform_quantile", one_ulp_up)
    assert draw() != committed


# ---- the transforms: right, and the same bits whatever numpy dispatches --------------------------
def test_the_log_uniform_quantile_is_the_exact_inverse_cdf():
    unit = np.random.default_rng(3).random(2000)
    exact_ends = log_uniform_quantile(np.array([0.0, 1.0]), 0.2, 5.0)
    assert exact_ends.tolist() == [0.2, 5.0]
    values = log_uniform_quantile(unit, 0.2, 5.0)
    # scipy's log-uniform (reciprocal) distribution, an independent implementation, to 2 ulp
    reference = stats.loguniform.ppf(unit, 0.2, 5.0)
    np.testing.assert_allclose(values, reference, rtol=5e-16, atol=0)
    assert np.all(np.diff(values[np.argsort(unit)]) >= 0)


def test_the_truncated_normal_quantile_is_the_exact_inverse_cdf():
    unit = np.random.default_rng(4).random(500)
    mean, sd, low, high = 0.0127, 0.003, 0.005, 0.02
    ends = truncated_normal_quantile(np.array([0.0, 1.0]), mean, sd, low, high)
    np.testing.assert_allclose(ends, [low, high], rtol=1e-15)
    values = truncated_normal_quantile(unit, mean, sd, low, high)
    reference = stats.truncnorm.ppf(unit, (low - mean) / sd, (high - mean) / sd, loc=mean, scale=sd)
    np.testing.assert_allclose(values, reference, rtol=1e-14, atol=0)
    # the median of a truncation symmetric about the mean is the mean
    assert truncated_normal_quantile(np.array([0.5]), 1.0, 0.5, 0.0, 2.0)[0] == pytest.approx(1.0, abs=1e-16)


#: Prints the bits of numpy's exp and of the design transforms on one set of inputs.
TRANSFORM_BITS = """
import hashlib, numpy as np
from pipeline.study.sampling import log_uniform_quantile, truncated_normal_quantile
unit = np.random.default_rng(5).random(4096)
print(hashlib.md5(np.exp(np.log(0.2) + unit * (np.log(5.0) - np.log(0.2))).tobytes()).hexdigest(),
      hashlib.md5(log_uniform_quantile(unit, 0.2, 5.0).tobytes()).hexdigest(),
      hashlib.md5(truncated_normal_quantile(unit[:512], 0.0127, 0.003, 0.005, 0.02).tobytes()).hexdigest())
"""


def _transform_bits(environment):
    done = subprocess.run([sys.executable, "-c", TRANSFORM_BITS], capture_output=True, text=True,
                          env={**os.environ, **environment}, timeout=120)
    assert done.returncode == 0, done.stderr
    return done.stdout.split()


def _has_avx512() -> bool:
    from numpy._core._multiarray_umath import __cpu_features__

    return bool(__cpu_features__.get("AVX512F"))


@pytest.mark.skipif(not _has_avx512(), reason="the switch changes numpy's dispatch on AVX-512 CPUs only")
def test_the_switch_moves_numpys_exp_but_not_the_design_transforms():
    """On an AVX-512 CPU, numpy's vector exp/log (the former design transform) gives other bits
    with its AVX-512 code switched off; the design transforms give the same bits either way."""
    numpy_here, *design_here = _transform_bits({})
    numpy_off, *design_off = _transform_bits(AVX512_OFF)
    assert numpy_here != numpy_off
    assert design_here == design_off


def test_a_truncation_far_in_a_tail_keeps_every_bit_it_can():
    """Bounds 11-12 sd above the mean (tail mass 2e-28): 2 p - 1 cancels about 92 bits there,
    which the extra precision gives back; scipy's tail-aware truncnorm is the reference."""
    unit = np.random.default_rng(6).random(200)
    values = truncated_normal_quantile(unit, 0.0, 1.0, 11.0, 12.0)
    reference = stats.truncnorm.ppf(unit, 11.0, 12.0)
    np.testing.assert_allclose(values, reference, rtol=1e-14, atol=0)
    assert np.all((values >= 11.0) & (values <= 12.0))


def test_the_users_mpmath_precision_does_not_reach_the_design():
    """A notebook that lowered mpmath's global precision draws the same design bits."""
    import mpmath

    unit = np.random.default_rng(7).random(64)
    before = (log_uniform_quantile(unit, 0.2, 5.0), truncated_normal_quantile(unit, 0.0127, 0.003, 0.005, 0.02))
    saved = mpmath.mp.prec
    try:
        mpmath.mp.prec = 12
        after = (log_uniform_quantile(unit, 0.2, 5.0), truncated_normal_quantile(unit, 0.0127, 0.003, 0.005, 0.02))
    finally:
        mpmath.mp.prec = saved
    assert all(np.array_equal(a, b) for a, b in zip(before, after))


def test_draws_in_concurrent_threads_give_the_same_bits():
    """Each call works in a context of its own, so threads drawing at once cannot change each
    other's precision."""
    from concurrent.futures import ThreadPoolExecutor

    unit = np.random.default_rng(8).random(200)
    alone = truncated_normal_quantile(unit, 0.0127, 0.003, 0.005, 0.02)
    with ThreadPoolExecutor(4) as pool:
        together = list(pool.map(lambda bounds: truncated_normal_quantile(unit, 0.0127, 0.003, *bounds),
                                 [(0.005, 0.02), (0.0, 0.1)] * 4))
    assert all(np.array_equal(result, alone) for result in together[::2])
    assert all(np.array_equal(result, together[1]) for result in together[1::2])
