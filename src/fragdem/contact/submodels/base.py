"""What a contact sub-model declares: its name and LIGGGHTS spelling, its parameters and the
per-contact history it keeps.

Validation of the parameters (Python API and case files), the case-file schema of
``[[interactions]]`` and ``[contact_model]``, the "has no effect" warnings and the table of
parameters in docs/physics.md are all made from these declarations
(:mod:`fragdem.contact.submodels.registry`).
"""
from __future__ import annotations

from dataclasses import dataclass

from ... import validation

#: Where a parameter is set: per material (``add_material``), per pair of materials
#: (``set_interaction`` / ``[[interactions]]``) or once for the model (``ContactModel`` /
#: ``[contact_model]``).
SCOPES = ("material", "pair", "global")


@dataclass(frozen=True)
class Parameter:
    """One parameter of a sub-model, with its unit and allowed range (``low``/``high``, open or
    closed at each end; None: unbounded)."""

    name: str
    unit: str
    scope: str
    liggghts_name: str
    description: str
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False

    def __post_init__(self):
        assert self.scope in SCOPES, self.scope

    def check(self, where: str, value) -> float:
        """The value as a float, or a ValidationError naming ``where``, the value and the
        range."""
        name = f"{where}{self.name}"
        if self.low is None and self.high is None:
            return validation.finite(name, value)
        if self.high is None:
            if self.low_open:
                return validation.positive(name, value) if self.low == 0.0 else \
                    validation.in_range(name, value, self.low, float("inf"), low_open=True,
                                        high_open=True)
            return validation.non_negative(name, value) if self.low == 0.0 else \
                validation.in_range(name, value, self.low, float("inf"), high_open=True)
        return validation.in_range(name, value, self.low, self.high, low_open=self.low_open,
                                   high_open=self.high_open)

    @property
    def range_text(self) -> str:
        """The allowed range as the docs table writes it, e.g. ``> 0`` or ``(0, 1]``."""
        if self.low is None and self.high is None:
            return "any"
        if self.high is None:
            return f"{'>' if self.low_open else '>='} {self.low:g}"
        return (f"{'(' if self.low_open else '['}{self.low:g}, {self.high:g}"
                f"{')' if self.high_open else ']'}")


@dataclass(frozen=True)
class SubModel:
    """A named implementation of one slot of the contact model.

    ``code`` is the integer the numba kernels branch on (unique within the slot);
    ``history`` names the per-contact history columns the model keeps (each a float per
    contact, stored with the contact and carried across neighbour rebuilds, reordering and
    checkpoints; a contact's columns beyond the tangential spring are those of its normal
    model, then those of its rolling-friction model, :attr:`fragdem.ContactModel.
    contact_history_columns`); ``history_reverses`` says for each column whether it changes
    sign when the contact's pair changes orientation (owner and partner swap at a neighbour
    rebuild: a vector of the owner relative to the partner does, a scalar does not);
    ``fragmentation`` names the fragmentation stage a normal model brings (registry of
    :mod:`fragdem.fragmentation.stage`), None for none."""

    slot: str
    name: str
    liggghts_name: str
    code: int
    description: str
    source: str
    parameters: tuple[Parameter, ...] = ()
    history: tuple[str, ...] = ()
    history_reverses: tuple[bool, ...] = ()
    fragmentation: str | None = None

    def __post_init__(self):
        assert len(self.history_reverses) == len(self.history), self.name

    @property
    def history_size(self) -> int:
        return len(self.history)
