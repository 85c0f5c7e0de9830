"""labkit: what students import in the lessons (``setup``, ``check``, envs, experts, plots)
and the instructor tools (``labkit release``, ``labkit grade``, ``labkit report``)."""

from labkit import progress
from labkit.selfcheck import check
from labkit.session import setup

__version__ = "0.1.0"

__all__ = ["setup", "check", "progress", "__version__"]
