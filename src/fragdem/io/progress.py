"""Progress bar of a run (tqdm): steps done, ETA, particle count and particle-steps per second.

The bar is shown only on a terminal by default, so runs under a batch system or with redirected
output print nothing at all.
"""
from __future__ import annotations

import sys
import time as _time
from collections.abc import Callable
from typing import IO

from tqdm import tqdm

from .. import validation
from ..errors import ValidationError

__all__ = ["Progress"]


def _rate_text(rate: float) -> str:
    return f"{rate:.3g}"


class Progress:
    """Progress of a run of ``total_steps`` steps.

    ``particle_count_fn`` (optional) returns the current number of particles; it is called by
    :meth:`update` when no count is passed.  ``enabled=None`` shows the bar only when
    ``sys.stderr`` is a terminal; ``False`` never shows anything, ``True`` always does.
    ``initial_step`` is the number of steps already done (a resumed run), so the ETA is right.

    :meth:`update` takes the total number of steps done so far (not an increment).  The postfix
    shows the particle count ``N`` and the throughput in particle-steps per second, averaged
    since the bar was created (steps times the particle count reported for them).
    """

    def __init__(self, total_steps: int, particle_count_fn: Callable[[], int] | None = None,
                 enabled: bool | None = None, *, initial_step: int = 0,
                 description: str = "steps", file: IO[str] | None = None,
                 clock: Callable[[], float] = _time.perf_counter) -> None:
        self._total = validation.integer_at_least("total_steps", total_steps, 0)
        self._done = validation.integer_at_least("initial_step", initial_step, 0)
        if self._done > self._total:
            raise ValidationError(f"initial_step = {initial_step!r} is out of range: must be "
                                  f"<= total_steps = {self._total}")
        if particle_count_fn is not None and not callable(particle_count_fn):
            raise ValidationError(f"particle_count_fn = {particle_count_fn!r} must be callable")
        self._count_fn = particle_count_fn
        stream = sys.stderr if file is None else file
        if enabled is None:
            try:
                enabled = bool(stream.isatty())
            except (AttributeError, ValueError):  # no isatty, or a closed stream
                enabled = False
        self._enabled = bool(enabled)
        self._clock = clock
        self._start = clock()
        self._particle_steps = 0.0
        self._bar = None
        if self._enabled:
            self._bar = tqdm(total=self._total, initial=self._done, desc=description,
                             unit="step", file=stream, dynamic_ncols=True, leave=True)

    @property
    def enabled(self) -> bool:
        return self._enabled

    @property
    def steps_done(self) -> int:
        return self._done

    @property
    def particle_steps_per_second(self) -> float:
        """Particle-steps per second since the start (0 before any time has passed)."""
        elapsed = self._clock() - self._start
        return self._particle_steps / elapsed if elapsed > 0.0 else 0.0

    def update(self, steps_done: int, particle_count: int | None = None) -> None:
        """Report that ``steps_done`` steps are done in total, with ``particle_count`` particles."""
        steps_done = validation.integer_at_least("steps_done", steps_done, 0)
        if steps_done < self._done:
            raise ValidationError(f"steps_done = {steps_done!r} is out of range: must be >= "
                                  f"{self._done}, the steps already reported")
        if particle_count is None and self._count_fn is not None:
            particle_count = self._count_fn()
        if particle_count is not None:
            particle_count = validation.integer_at_least("particle_count", particle_count, 0)
        delta = steps_done - self._done
        self._done = steps_done
        if particle_count is not None:
            self._particle_steps += float(delta) * particle_count
        if self._bar is None:
            return
        postfix = f"particle-steps/s={_rate_text(self.particle_steps_per_second)}"
        if particle_count is not None:
            postfix = f"N={particle_count}, " + postfix
        self._bar.set_postfix_str(postfix, refresh=False)
        self._bar.update(delta)

    def close(self) -> None:
        """Finish the bar (idempotent)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()
