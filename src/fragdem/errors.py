"""Exceptions raised by fragdem.

Every problem with user input raises :class:`ValidationError` (a ``ValueError``) whose message
names the parameter, the offending value and what is allowed.
"""


class ValidationError(ValueError):
    """Invalid user input: the message names the parameter, the value and the allowed range."""


class SimulationError(RuntimeError):
    """The simulation cannot continue (for example a numerical instability)."""
