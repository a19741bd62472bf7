"""The sample stage: study file -> ``data/<name>/design.parquet``, one row per realization.

The design fixes everything random about the study (each realization's seed, the Sobol
sample's parameter values), so every later stage is a deterministic function of it. It records
the study hash (sampling-relevant keys and the BHA file's bytes) that later stages compare with
the study file, and the design hash that every part of the results carries.
"""

from __future__ import annotations

import pandas as pd

from ..model.params import ConfigError, load_params
from ..study.sampling import build_design
from ..store import StudyStore

#: Peak memory of building a design, bytes per realization: 634 MB peak RSS for 163,864
#: realizations (the tiny study with sensitivity.n = 16384), of which about 200 MB is the
#: interpreter and its libraries: (634 - 200) MB / 163,864 = 2.65 kB, rounded up.
DESIGN_BYTES_PER_REALIZATION = 2800

#: What the process itself takes before the design (interpreter, numpy, pandas, numba), bytes.
BASE_BYTES = 250 * 2**20


def design_size(study) -> tuple[int, int]:
    """(scenario realizations, Sobol realizations) of the study's design, without building it:
    the replicates of every expanded scenario, and N (D + 2) R for a first-order Saltelli design."""
    scenarios = sum(spec.replicates for spec in study.expanded_scenarios())
    sensitivity = study.sensitivity
    sobol = 0 if sensitivity is None else sensitivity.n * (len(sensitivity.parameters) + 2) * sensitivity.replicates
    return scenarios, sobol


def available_memory() -> int | None:
    """Bytes this machine can give a process now (MemAvailable of /proc/meminfo), or None."""
    try:
        for line in open("/proc/meminfo", encoding="ascii"):
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def check_design_memory(study, study_file, available: int | None = None) -> None:
    """Refuse, before any memory is spent, a design whose building would not fit in memory."""
    available = available_memory() if available is None else available
    if available is None:
        return
    scenarios, sobol = design_size(study)
    need = (scenarios + sobol) * DESIGN_BYTES_PER_REALIZATION + BASE_BYTES
    if need > available:
        key = "sensitivity.n" if sobol >= scenarios else "scenarios"
        raise ConfigError(key, f"the design has {scenarios + sobol:,} realizations ({scenarios:,} scenario, "
                          f"{sobol:,} Sobol); building it takes about {need / 2**30:.1f} GiB "
                          f"({DESIGN_BYTES_PER_REALIZATION / 1e3:g} kB each, measured), more than the "
                          f"{available / 2**30:.1f} GiB this machine has available: use fewer", str(study_file))


def run_sample(study, study_file, log=print) -> tuple[StudyStore, pd.DataFrame]:
    """Draw and write the study's design; returns the store and the design."""
    check_design_memory(study, study_file)
    store = StudyStore(study, study_file)
    with store.lock("bha sample", log=log):
        base = load_params(study.bha_path)
        design = build_design(study, base, source=store.study_file)
        store.write_design(design, base.to_dict())
    return store, design
