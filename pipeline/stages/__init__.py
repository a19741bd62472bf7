"""The pipeline's stages, one module each, mirroring ``dvc.yaml``.

Every stage has the same contract: a validated study and the name of its file in, files out
through the rooms of a :class:`pipeline.store.StudyStore` (``store.design``, ``store.results``,
...), a summary back. A stage first takes the study's lock, then verifies every input it reads
(and refuses, naming the stale file and the command that brings it up to date), then works. No
stage imports another stage.

- :mod:`.sample`: study -> ``design.parquet``
- :mod:`.simulate`: design -> ``results/``, ``trajectories/`` (dask; the client writes)
- :mod:`.analyze`: results -> ``analysis/``, ``metrics.json``, ``plots/``
- :mod:`.report`: analysis (+ results, trajectories) -> ``reports/<name>.html``
"""
