"""Progress for a loop that lives in the student's own function (a training loop an exercise writes)."""

from __future__ import annotations

import contextlib


@contextlib.contextmanager
def optimizer_steps(total: int, desc: str):
    """A progress bar over the optimizer steps taken inside the block, by any torch optimizer: the cell
    that calls a student's training function shows how far it is without the function knowing of it.
    A step the block takes beyond ``total`` still counts (the bar then reads above 100 %)."""
    from torch.optim.optimizer import register_optimizer_step_post_hook
    from tqdm.auto import tqdm

    bar = tqdm(total=total, desc=desc, unit="step", miniters=max(1, total // 100))
    handle = register_optimizer_step_post_hook(lambda optimizer, args, kwargs: bar.update(1))
    try:
        yield bar
    finally:
        handle.remove()
        bar.close()
