"""The autograder: a declared pipeline of small steps (see :mod:`labkit.grader.pipeline`)."""
