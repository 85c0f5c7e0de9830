"""The hidden checks of a lesson: ``tests/autograder/<stem>.py``, loaded by file path."""
from __future__ import annotations

import hashlib
import importlib.util
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType


@dataclass
class HiddenTests:
    lesson: str
    module: ModuleType
    digest: str        # content hash: part of the resume key, so edited checks re-grade

    def probe(self, exercise: str):
        return getattr(self.module, f"probe_{exercise}", None)

    def judge(self, exercise: str):
        return getattr(self.module, f"judge_{exercise}", None)

    @property
    def parameters(self) -> dict:
        return dict(getattr(self.module, "GRADING_PARAMETERS", {}))


def load_hidden_tests(root: Path, lesson: str) -> HiddenTests:
    path = root / "tests" / "autograder" / f"{lesson}.py"
    if not path.exists():
        raise FileNotFoundError(f"no hidden tests for lesson {lesson} at {path}")
    spec = importlib.util.spec_from_file_location(f"labkit_autograder_{lesson}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return HiddenTests(lesson, module, hashlib.sha256(path.read_bytes()).hexdigest()[:16])
