"""Budgets and resource limits of one grading kernel (one dataclass, defaults documented here)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

# Limits measured on the reference (labkit grade, labkit mutants, the course's mistakes): a cell the reference
# ran may take time_factor times the reference's own time for it, never less than cell_floor nor more than
# cell_timeout; the notebook notebook_floor plus time_factor times the reference's cells, plus cell_timeout for
# each cell the reference did not run (a student's own cell, an experiment it left out). So a loop that never
# ends costs half a minute, not three, and a correct but slower notebook keeps ten times the reference's pace.
# (labkit mutants, whose notebooks are the solution's but for one edit, uses MUTANT_TIMES.)
TIME_FACTOR = 10.0
CELL_FLOOR = 30.0
NOTEBOOK_FLOOR = 120.0
MUTANT_TIMES = {"time_factor": 5.0, "cell_floor": 10.0, "notebook_floor": 30.0}


@dataclass(frozen=True)
class Limits:
    cell_timeout: float = 180.0  # seconds one notebook cell may run
    notebook_timeout: float = 900.0  # seconds all notebook cells may run together
    probe_timeout: float = 90.0  # seconds one probe (hidden check call) may run
    memory_bytes: int = 8 * 2**30  # address space of the kernel (torch maps ~2 GB at import)
    cpu_seconds: int = 3600  # CPU time of the kernel process, all threads summed
    processes: int = 512  # processes + threads of the run's uid (RLIMIT_NPROC)
    file_bytes: int = 2**30  # largest file the kernel may write
    open_files: int = 1024  # open file descriptors
    output_bytes: int = 2_000_000  # notebook output kept per cell
    evidence_bytes: int = 64 * 2**20  # size cap of the evidence channel per probe
    threads: int = 2  # OMP/MKL threads in the kernel
    no_network: bool = True  # (kept for callers; the sandbox always has its own network namespace)
    base_uid: int = 61000  # sandbox uid = base_uid + worker slot (root only)
    tmp_bytes: int = 2**30  # size of the kernel's private /tmp and of its /dev/shm (tmpfs)
    sandbox: bool = True  # False = --no-sandbox: no bwrap (a container that is the sandbox)
    experiments: bool = False  # True runs every cell; False leaves out experiment cells no verdict reads (skipping.py)
    measured: tuple = ()  # ((cell id, reference seconds), ...): the reference's cell times (measured_from)
    time_factor: float = TIME_FACTOR  # a measured cell may take this many times the reference's time...
    cell_floor: float = CELL_FLOOR  # ...but never less than this many seconds
    notebook_floor: float = NOTEBOOK_FLOOR  # seconds the measured notebook limit adds for the kernel's own pace

    def cell_limit(self, cell_id) -> float:
        """Seconds the cell ``cell_id`` may run: from the reference's time where it ran that cell."""
        t = dict(self.measured).get(cell_id)
        return self.cell_timeout if t is None else min(self.cell_timeout, max(self.cell_floor, self.time_factor * t))

    def notebook_limit(self, cell_ids) -> float:
        """Seconds all of ``cell_ids`` (the cells a run executes) may run together."""
        if not self.measured:
            return self.notebook_timeout
        times = dict(self.measured)
        known = sum(times[c] for c in cell_ids if c in times)
        unknown = sum(1 for c in cell_ids if c not in times)
        return min(self.notebook_timeout, self.notebook_floor + self.time_factor * known + self.cell_timeout * unknown)

    def rlimits(self) -> dict:
        keys = ("memory_bytes", "cpu_seconds", "processes", "file_bytes", "open_files")
        return {k: v for k, v in asdict(self).items() if k in keys}


def measured_from(limits: Limits, cell_seconds: dict | None) -> Limits:
    """``limits`` with the reference's measured cell times (cell id -> seconds), which then bound each cell."""
    if not cell_seconds:
        return limits
    return replace(limits, measured=tuple(sorted((str(k), float(v)) for k, v in cell_seconds.items())))
