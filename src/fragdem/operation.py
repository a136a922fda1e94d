"""The base class of what runs between time steps on a trigger (writers, feeds, checks).

In its own module so that operations (fragdem.feed, fragdem.outputs) do not import the
simulation, and the simulation imports none of them."""
from __future__ import annotations

import typing

if typing.TYPE_CHECKING:  # pragma: no cover
    from .simulation import Simulation


class Operation:
    """Something that runs after a step whenever ``step % every == 0`` (writers, checks).

    Operations run in order of ``order`` (then of registration); checkpoints use a high order
    so they are written after every other output of the step."""

    every: int = 1
    order: int = 0

    def due(self, simulation: "Simulation") -> bool:
        """Whether it runs after the step just done (``simulation.step``): every ``every``
        steps; an operation with its own schedule (a stream feed) says so here."""
        return simulation.step % self.every == 0

    def steps_until_due(self, simulation: "Simulation") -> int:
        """The number n >= 1 of steps after which it may next be due (after step
        ``simulation.step + n``; it is not due after the steps before): the loop of quiet
        steps (fragdem.multistep) stops there. Must agree with :meth:`due`."""
        return self.every - simulation.step % self.every

    def attach(self, simulation: "Simulation"):
        """Called once when the operation is added."""

    def __call__(self, simulation: "Simulation"):
        raise NotImplementedError

    def close(self, simulation: "Simulation"):
        """Called at the end of every run()."""
