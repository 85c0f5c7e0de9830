"""Budgets and resource limits of one grading kernel (one dataclass, defaults documented here)."""

from __future__ import annotations

from dataclasses import asdict, dataclass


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

    def rlimits(self) -> dict:
        keys = ("memory_bytes", "cpu_seconds", "processes", "file_bytes", "open_files")
        return {k: v for k, v in asdict(self).items() if k in keys}
