"""The sweep's Zarr (v3) store; imports nothing of model/ or pipeline.analysis (the sweep layer hands it plain data).

schema: every status, status group, flag vocabulary, variable name, unit and long name; the hash text.
labels: the winning start's label (StartLabel). layout: the empty datasets, their attributes and chunks.
compat: whether a sweep may write a store (layout version, grid, undamaged files); creating one.
state: read-back (StoredState, a point's stored solution). writer: StoreWriter. journal: the writer's record
format. lock: StoreLock. integrity: a store's files checked. errors: refusals. synthetic: stores from known
curves (tests, benchmarks).

The store is data only: nothing read from it (arrays, attributes, the journal) is ever executed, so opening a
store from someone else is safe.
"""
