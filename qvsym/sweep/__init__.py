"""Stage 6, sweeps: chunked, checkpointed, resumable grids over parameters.

:mod:`~qvsym.sweep.engine` defines the sweep and runs it; :mod:`~qvsym.sweep.quantities`
computes what a map shows at each point; :mod:`~qvsym.sweep.store` checkpoints chunks;
:mod:`~qvsym.sweep.backends` runs them in process, in a local pool or on Dask.

Imports: :mod:`qvsym.dynamics` and the stages below it.
"""
