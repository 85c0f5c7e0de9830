"""Judging and scoring, in the grader's own process: evidence against the reference → outcomes."""
