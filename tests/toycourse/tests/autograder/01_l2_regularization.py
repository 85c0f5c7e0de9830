"""Hidden checks of the toy course (see tests/toycourse/README.md), written on the authoring kit."""

from labkit.grader.authoring import Recorder, close, judge, kernel, probe, value

GRADING_PARAMETERS = {"N": 5}


@kernel
def draw_matrix(rng):
    """Shared by the probe (in the kernel) and the judge (here): the same draw from the same rng."""
    return rng.normal(size=(3, 4))


@probe("q1_square")
def square_of_a_random_matrix(ns, rng):
    return {"y": ns["square"](draw_matrix(rng))}


@judge("q1_square")
def square_matches(got, ref, ctx):
    x = draw_matrix(ctx.rng("q1_square"))
    return [
        close(got, {"y": x**2}, "y", "square of a random matrix", case=f"a random {x.shape[0]}×{x.shape[1]} matrix")
    ]


@probe("q2_add", uses=["q1_square"])
def add_a_number(ns, rng):
    with Recorder(ns, {"square": None}) as rec:
        s = ns["add"](float(rng.normal()), 2.0)
    return {"s": s, "n": ns["N"], "squares": rec.count("square")}


@judge("q2_add")
def add_matches(got, ref, ctx):
    return [
        close(got, ref, "s", "sum of a random number and 2"),
        close(got, ref, "n", "N from the injected parameters"),
        close(got, ref, "squares", "square() not called by add()", weight=0)
        if value(got, "squares")
        else close(got, ref, "n", "N from the injected parameters", weight=0),
    ]
