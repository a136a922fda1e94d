"""Exceptions raised by fragdem.

Every problem with user input raises :class:`ValidationError` (a ``ValueError``) whose message
names the parameter, the offending value and what is allowed.
"""


class ValidationError(ValueError):
    """Invalid user input: the message names the parameter, the value and the allowed range."""


class SimulationError(RuntimeError):
    """The simulation cannot continue (for example a numerical instability)."""


class SimulationInterrupted(SimulationError):
    """SIGINT or SIGTERM stopped a run after a complete step; a checkpoint was written."""

    def __init__(self, message: str, checkpoint: str | None = None, signal_name: str = ""):
        super().__init__(message)
        self.checkpoint = checkpoint
        self.signal_name = signal_name
