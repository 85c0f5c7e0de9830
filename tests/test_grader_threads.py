"""The job function shares nothing between submissions graded at once, as on a Dask worker with several
threads: each submission's judge errors land in its own log, and only there."""

from __future__ import annotations

import dataclasses
import threading

from conftest import TOY, TOY_LESSON, toy_solution, with_cell

from labkit import contract
from labkit.grader import job as job_function
from labkit.grader.backends import uid_slots
from labkit.grader.judging import reference
from labkit.grader.records.lessons import from_course
from labkit.grader.records.results import ExerciseStatus, Job, SubmissionStatus
from labkit.grader.sandboxed.limits import Limits

# Appended to the toy course's hidden checks: q1's judge waits until both submissions' judges run, then
# raises with a marker of the submission it judges (its student's value).
RAISING_JUDGE = """

import threading as _threading

_BOTH = _threading.Barrier(2, timeout=180)


@judge("q1_square")
def square_matches(got, ref, ctx):
    import numpy as _np

    if _np.array_equal(got["y"], ref["y"]):  # the reference judged against itself (before any submission)
        return [close(got, ref, "y", "square of a random matrix")]
    _BOTH.wait()  # both submissions' judges are running now, in two threads
    raise RuntimeError(f"judge-marker-{int(got['y'].ravel()[0])}")
"""


def test_two_submissions_judged_in_two_threads_keep_their_own_judge_errors():
    base = from_course(TOY, TOY_LESSON)
    lesson = dataclasses.replace(
        base, hidden_source=base.hidden_source + RAISING_JUDGE, hidden_path="", digest=base.digest + "-threads"
    )
    with uid_slots.slot() as n:
        evidence = job_function.run(reference.job(lesson, 5, Limits()), n)
    subs = {
        marker: contract.dumps(
            with_cell(
                toy_solution(),
                f"import numpy as np\ndef square(x):\n    return np.zeros(np.shape(x)) + {marker}",
                replace="q1_square",
            )
        )
        for marker in (1111, 2222)
    }
    got = {}

    def grade(marker):
        job = Job(subs[marker].encode(), lesson, 5, evidence, Limits(), (), f"{TOY_LESSON}.ipynb", f"s{marker}")
        with uid_slots.slot() as slot:  # as a Dask worker's job: a slot per running job
            got[marker] = job_function.run(job, slot)

    threads = [threading.Thread(target=grade, args=(m,)) for m in subs]
    for t in threads:
        t.start()
    for t in threads:
        t.join(600)
    assert set(got) == {1111, 2222}
    for marker, other in ((1111, 2222), (2222, 1111)):
        g = got[marker]
        assert g.status == SubmissionStatus.GRADED, g.log
        q1 = next(o for o in g.outcomes if o.exercise == "q1_square")
        assert q1.status == ExerciseStatus.ERROR and q1.points == 0
        log = "\n".join(g.log)
        assert f"judge-marker-{marker}" in log, log
        assert f"judge-marker-{other}" not in log, log
        assert log.count("judge of q1_square failed") == 1, log
