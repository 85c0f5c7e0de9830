"""The autograder (``labkit grade``, ``labkit gradescope``). Its folders show its architecture:

* :mod:`labkit.grader.pipeline` — ``labkit grade``'s stages, declared in order (the head process);
  :mod:`labkit.grader.job` — the one job function every backend runs; :mod:`labkit.grader.submission`
  — steps 1–5 for one submission, plain data in and out;
* ``sandboxed/`` — the run inside the sandbox: load, prepare, execute (the sandboxed kernel), probe
  (grader side and the code sent into the kernel), the evidence they return, the kernel's limits;
* ``judging/`` — judging and scoring: the hidden checks loaded, the judges' checks, the scoring rule,
  the reference evidence;
* ``records/`` — records and pages: the typed records (job, result, manual layer), the lesson record,
  finding submissions, grades.csv / results.json / state files, manual scores, answers pages, LMS
  files, the feedback page and the summary;
* ``backends/`` — where jobs run: the ``-j`` process pool, a Dask cluster, a Gradescope container,
  and the sandbox uid slots they claim;
* ``authoring/`` — the kit the hidden checks (``tests/autograder/``) are written on.
"""
