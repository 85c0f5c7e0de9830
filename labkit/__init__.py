"""labkit: what students import in the lessons (``setup``, ``check``, envs, experts, plots)
and the instructor tools (``labkit release``, ``labkit grade``, ``labkit report``)."""
__version__ = "0.1.0"

from labkit.session import setup  # noqa: E402
from labkit.selfcheck import check  # noqa: E402

__all__ = ["setup", "check", "__version__"]
