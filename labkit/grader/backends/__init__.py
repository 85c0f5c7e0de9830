"""Where jobs run — the ``-j`` process pool, a Dask cluster, a Gradescope container — and the sandbox uid
slots they claim. Each runs the one job function, :func:`labkit.grader.job.run`."""
