"""Composition of the contact model from named sub-models, validated once when it is built.

One sub-model per slot (:mod:`fragdem.contact.submodels`, where each declares its parameters
and history):
``normal``: ``"hertz"`` (LIGGGHTS ``model hertz``), ``"hooke"`` (``model hooke``, with
``characteristic_velocity``), ``"hooke/hysteresis"`` (``model hooke/hysteresis``: hooke with
plastic hysteresis and adhesion, also with ``characteristic_velocity``) or
``"hertz/fragmentation/bruchmueller"`` (the Hertz force plus the Bruchmueller fragmentation
stage, seed document);
``tangential``: ``"history"`` or ``"no_history"``;
``rolling_friction``: ``"off"``, ``"cdt"``, ``"epsd"`` or ``"epsd2"``;
``cohesion``: ``"off"``, ``"sjkr"`` or ``"sjkr2"``.
The same model serves particle-particle, plane-wall and mesh-wall contacts.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, fields

import numpy as np

from .. import validation
from ..errors import ValidationError
from .submodels import registry
from .submodels.base import SubModel

NORMAL_MODELS = registry.names("normal")
TANGENTIAL_MODELS = registry.names("tangential")
ROLLING_FRICTION_MODELS = registry.names("rolling_friction")
COHESION_MODELS = registry.names("cohesion")
FINES_MODES = ("lump", "ledger")
GLOBAL_PARAMETERS = registry.parameters("global")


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
    rolling_friction: str = "off"
    cohesion: str = "off"
    characteristic_velocity: float | None = None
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
        for slot in registry.SLOTS:
            validation.choice(f"contact_model.{slot}", getattr(self, slot),
                              registry.names(slot))
        for name, parameter in GLOBAL_PARAMETERS.items():
            value = getattr(self, name)
            readers = [model.name for model in self.sub_models().values()
                       if parameter in model.parameters]
            if value is None:
                if readers:
                    raise ValidationError(
                        f"contact_model.{name} is missing: {readers[0]!r} needs it "
                        f"({parameter.description}, {parameter.unit}; LIGGGHTS "
                        f"{parameter.liggghts_name})")
                continue
            object.__setattr__(self, name, parameter.check("contact_model.", value))
        if self.normal == "hooke/hysteresis" and self.rolling_friction != "off":
            # (which normal stiffness and force LIGGGHTS' rolling models read from this model
            # is not measured yet)
            raise ValidationError(
                f"contact_model.rolling_friction = {self.rolling_friction!r} with normal = "
                "'hooke/hysteresis' is not supported: rolling friction is not checked against "
                "LIGGGHTS with this normal model; allowed: rolling_friction = 'off'")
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

    def sub_models(self) -> dict[str, SubModel]:
        """The chosen sub-model of each slot."""
        return {slot: registry.model(slot, getattr(self, slot)) for slot in registry.SLOTS}

    @property
    def fragmentation_model(self) -> str | None:
        """The fragmentation stage the normal model brings ("bruchmueller"), or None."""
        return registry.model("normal", self.normal).fragmentation

    @property
    def fragmentation(self) -> bool:
        """True when the normal model brings a fragmentation stage."""
        return self.fragmentation_model is not None

    def used_parameters(self) -> dict[str, str]:
        """{parameter name: "slot = 'model'"} of every parameter the chosen sub-models read."""
        used = {}
        for slot, model in self.sub_models().items():
            for parameter in model.parameters:
                used.setdefault(parameter.name, f"{slot} = {model.name!r}")
        return used

    def required_pair_parameters(self) -> list[tuple[str, str]]:
        """(name, "slot = 'model'") of the pair parameters the chosen sub-models read."""
        pair = registry.parameters("pair")
        return [(name, reader) for name, reader in self.used_parameters().items()
                if name in pair]

    @functools.cached_property
    def kernel_codes(self) -> np.ndarray:
        """The code of each slot's model, in the order the kernels read them
        (fragdem.contact.law.CODE_*), then the column at which the rolling-friction model's
        history starts in the contact history (after the normal model's; law.CODE_*). Made
        once."""
        models = self.sub_models()
        return np.array([model.code for model in models.values()]
                        + [models["normal"].history_size], np.int64)

    @functools.cached_property
    def kernel_constants(self) -> np.ndarray:
        """The global parameters, in the order the kernels read them (NaN where not used).
        Made once."""
        return np.array([math.nan if getattr(self, name) is None else getattr(self, name)
                         for name in GLOBAL_PARAMETERS], np.float64)

    @property
    def kernel_arguments(self) -> tuple:
        """(kernel_codes, kernel_constants), the model arguments of the contact kernels, with
        None for the codes of hertz + tangential history without rolling friction and
        cohesion: the kernels have a compiled version of their own for that
        (fragdem.contact.law.kernel_model)."""
        return (None if not self.kernel_codes.any() else self.kernel_codes,
                self.kernel_constants)

    @property
    def contact_history_columns(self) -> tuple[str, ...]:
        """The names of the per-contact history columns beyond the tangential spring: those the
        normal model declares, then those of the rolling-friction model
        (registry.HISTORY_SLOTS), e.g. ("max_overlap",) for hooke/hysteresis or the three
        components of the rolling spring torque of epsd."""
        models = self.sub_models()
        return tuple(column for slot in registry.HISTORY_SLOTS for column in models[slot].history)

    @property
    def contact_history_reverses(self) -> np.ndarray:
        """For each of :attr:`contact_history_columns`: whether it changes sign when the pair's
        orientation (owner, partner) changes."""
        models = self.sub_models()
        return np.array([reverses for slot in registry.HISTORY_SLOTS
                         for reverses in models[slot].history_reverses], np.bool_)

    @classmethod
    def field_names(cls) -> list[str]:
        return [f.name for f in fields(cls)]

    def state_dict(self) -> dict:
        """Every field (None where not set): see :mod:`fragdem.state_dict`."""
        return {name: getattr(self, name) for name in self.field_names()}

    @classmethod
    def from_state_dict(cls, state) -> "ContactModel":
        """The model of a :meth:`state_dict`; absent fields take their defaults (states written
        before a field existed). Unknown fields are refused naming them; the values are
        checked as by the constructor."""
        from ..state_dict import StateReader
        state = StateReader.of(state)
        names = cls.field_names()
        state.refuse_unknown(names, "settings")
        return cls(**{name: state.value(name, "plain") for name in names if name in state})
