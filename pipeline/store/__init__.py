"""The study's files on disk: the one package that reads and writes ``data/<name>/``.

Every stage goes through a :class:`StudyStore` (:mod:`.study_store`); nothing else opens a file
under ``data/``. The store holds one room per kind of file, each of which writes its files and
reads them back verified against the links below: the paths (:mod:`.layout`), the design
(:mod:`.design`), the results parts and trajectory files (:mod:`.results`, read once per file
identity by :mod:`.verified`), the end states (:mod:`.end_states`), the rare-event estimates
(:mod:`.rare_events`), the run log (:mod:`.run_log`), the analysis tables, metrics, plots and
report (:mod:`.analysis_outputs`). Beside them: the schemas (what each file's metadata must
say), validation on read (:mod:`.files`), atomic writes (:mod:`.atomic`) and the study lock
(:mod:`.lock`).

Layout under ``data/<name>/``::

    design.parquet                         bha sample: one row per realization
    results/part-FFFFFFF-LLLLLLL.parquet   bha simulate: realizations F..L (inclusive)
    trajectories/trajectories-F-L.parquet  bha simulate: the recorded members of that part
    analysis/*.parquet, analysis/manifest.json, metrics.json, plots/*.csv   bha analyze
    rare_events/rare-S-D-rNN.parquet       bha simulate: one rare-event estimate per scenario and repeat
    end_states/states-F-L.npz              bha simulate (execution.keep_end_states): where part F..L stopped
    runs.jsonl                             one line per bha simulate run (timings; a log)
    .lock                                  held by the one process writing the study

The provenance chain: each file records what it was made from, and each stage checks the
links it reads before it does anything.

- ``design.parquet`` records the *study hash*: a digest of the study's sampling-relevant
  content (seed, simulation, scenarios, sweeps, grids, audit, sensitivity) and of the BHA
  file's bytes, and the *design hash* (:func:`design_hash`). A study file changed since
  ``bha sample`` in any of those keys makes the design stale.
- every part and trajectory file records the design hash and its realization range.
- ``analysis/manifest.json`` (written last) records the design hash, the *results hash* (a
  digest of the parts' content digests), the *options hash* (of the study's ``analysis``
  section) and the digest of every table it lists; a table it does not list is never read.
- the report records the manifest's digest.

Every Parquet file carries, in its metadata key ``bha``, its ``kind``, its provenance and the
digest of its content as a reader sees it (:func:`frame_digest`); reading verifies the footer,
Parquet's page checksums and that digest, so a truncated, corrupt, foreign or edited file is
named in one line instead of surfacing as a traceback.
"""


import importlib
from typing import TYPE_CHECKING

from .errors import StoreError, StudyLocked, display_path

if TYPE_CHECKING:  # what the names below are (and what the import graph checks see)
    from .files import (
        FORMAT_VERSION,
        METADATA_KEY,
        design_hash,
        frame_digest,
        json_digest,
        read_metadata,
        read_table,
        read_trajectory_file,
        write_table,
        write_trajectory_file,
    )
    from .design import SAMPLING_KEYS
    from .layout import StudyLayout
    from .results import PartInfo, Results, ResultsScan, results_hash
    from .study_store import StudyStore

#: every other name of the store and the module it comes from, imported on first use: the
#: command line needs only the errors, and the files' modules import pandas and pyarrow
_LAZY = {
    **dict.fromkeys(("FORMAT_VERSION", "METADATA_KEY", "design_hash", "frame_digest", "json_digest", "read_metadata",
                     "read_table", "read_trajectory_file", "write_table", "write_trajectory_file"), ".files"),
    "SAMPLING_KEYS": ".design",
    "StudyLayout": ".layout",
    **dict.fromkeys(("PartInfo", "Results", "ResultsScan", "results_hash"), ".results"),
    "StudyStore": ".study_store",
}

__all__ = [
    "FORMAT_VERSION", "METADATA_KEY", "SAMPLING_KEYS", "PartInfo", "Results", "ResultsScan", "StoreError",
    "StudyLayout", "StudyLocked", "StudyStore", "design_hash", "display_path", "frame_digest", "json_digest",
    "read_metadata", "read_table", "read_trajectory_file", "results_hash", "write_table", "write_trajectory_file",
]


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
