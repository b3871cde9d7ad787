"""Studies above both engines: parameter sweeps (and, later, the atlas) run as tasks on Dask.

``studies.executor`` is the one way tasks reach Dask (an embedded LocalCluster, or any cluster by
address); ``studies.sweep`` expands a grid of scene overrides into content-addressed tasks and keeps
their results; ``studies.sweep_cli`` is the ``dersim sweep`` subcommand.
"""
