"""Running the simulation: what a worker runs, the batches and the executor, the dask cluster and its
workers' code check, the rare-event runs, a member replayed exactly, and forked processes for
independent pieces of a stage (the code fingerprint every result carries is
:mod:`pipeline.store.provenance`'s)."""
