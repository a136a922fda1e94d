"""Composition of the contact model from named sub-models, validated once when it is built.

``normal``: ``"hertz"`` (LIGGGHTS ``model hertz``) or ``"hertz/fragmentation/bruchmueller"``
(the same Hertz force plus the Bruchmueller fragmentation stage, seed document).
``tangential``: ``"history"`` (LIGGGHTS ``tangential history``).
The same model serves particle-particle and particle-wall contacts.
"""
from __future__ import annotations

from dataclasses import dataclass, fields

from .. import validation
from ..errors import ValidationError

NORMAL_MODELS = ("hertz", "hertz/fragmentation/bruchmueller")
TANGENTIAL_MODELS = ("history",)
FINES_MODES = ("lump", "ledger")


@dataclass(frozen=True)
class ContactModel:
    """Contact law and fragmentation settings.

    Keywords of the seed document: ``limit_force`` (limitForce, default off),
    ``tangential_damping`` (default on), ``unresolved_fragmentation`` (default off).
    Settings the seed hard-codes and fragdem exposes (defaults follow the seed):
    ``fragmentation_interval`` = 20 steps, ``max_fragments`` = 50, ``growth_rate`` = 0.03
    (volume fraction per step), ``growth_overlap_limit`` = 0.05: a growing fragment waits while
    its largest overlap exceeds this fraction of its radius, so growth never stores more elastic
    energy than contacts at that overlap hold (see docs/physics.md).
    ``min_breakage_diameter`` = 0 m: particles smaller than this take no damage (a protection of
    the time step against ever smaller fragments; 0 = no limit, as in the seed).
    ``fines``: "lump" or "ledger" for mass too fine to resolve.
    ``seed``: key of all random draws. ``fragment_size_classes``: K halving classes of the
    unresolved PSD (default 6); ``psd_output_classes``: how many of them are written to output
    (default all).
    """

    normal: str = "hertz"
    tangential: str = "history"
    limit_force: bool = False
    tangential_damping: bool = True
    unresolved_fragmentation: bool = False
    fragmentation_interval: int = 20
    max_fragments: int = 50
    growth_rate: float = 0.03
    growth_overlap_limit: float = 0.05
    min_breakage_diameter: float = 0.0
    fines: str = "lump"
    seed: int = 0
    fragment_size_classes: int = 6
    psd_output_classes: int | None = None

    def __post_init__(self):
        validation.choice("contact_model.normal", self.normal, NORMAL_MODELS)
        validation.choice("contact_model.tangential", self.tangential, TANGENTIAL_MODELS)
        for name in ("limit_force", "tangential_damping", "unresolved_fragmentation"):
            if not isinstance(getattr(self, name), bool):
                raise ValidationError(f"contact_model.{name} = {getattr(self, name)!r} must be "
                                      "true or false")
        validation.integer_at_least("contact_model.fragmentation_interval",
                                    self.fragmentation_interval, 1)
        validation.integer_at_least("contact_model.max_fragments", self.max_fragments, 2)
        object.__setattr__(self, "growth_rate", validation.in_range(
            "contact_model.growth_rate", self.growth_rate, 0.0, 1.0, low_open=True))
        object.__setattr__(self, "growth_overlap_limit", validation.in_range(
            "contact_model.growth_overlap_limit", self.growth_overlap_limit, 0.0, 1.0,
            low_open=True))
        object.__setattr__(self, "min_breakage_diameter", validation.non_negative(
            "contact_model.min_breakage_diameter", self.min_breakage_diameter))
        validation.choice("contact_model.fines", self.fines, FINES_MODES)
        validation.integer_at_least("contact_model.seed", self.seed, 0)
        validation.integer_at_least("contact_model.fragment_size_classes",
                                    self.fragment_size_classes, 1)
        if self.psd_output_classes is not None:
            validation.integer_at_least("contact_model.psd_output_classes",
                                        self.psd_output_classes, 1)
            if self.psd_output_classes > self.fragment_size_classes:
                raise ValidationError(
                    f"contact_model.psd_output_classes = {self.psd_output_classes} is out of "
                    f"range: must be <= fragment_size_classes = {self.fragment_size_classes}")

    @property
    def fragmentation(self) -> bool:
        """True when the Bruchmueller fragmentation stage is active."""
        return self.normal == "hertz/fragmentation/bruchmueller"

    @classmethod
    def field_names(cls) -> list[str]:
        return [f.name for f in fields(cls)]
