"""The registry of contact sub-models: one row per model, the columns of the per-pair parameter
table, and the case-file / docs views made from the declarations.

Adding a sub-model: write its module (declaration + numba formula) in this package, add its
declaration to ``MODELS`` below and its branch to the slot's dispatch in
:mod:`fragdem.contact.law` (docs/architecture.md works through an example).
"""
from __future__ import annotations

from .base import Parameter, SubModel
from .cohesion_sjkr import SJKR, SJKR2
from .normal_hertz import HERTZ, HERTZ_BRUCHMUELLER
from .normal_hooke import HOOKE
from .normal_hooke_hysteresis import HOOKE_HYSTERESIS
from .rolling_friction import CDT, EPSD, EPSD2
from .tangential_history import HISTORY
from .tangential_no_history import NO_HISTORY

#: The slots of a contact model, in the order a contact evaluates them, and their default model.
SLOTS = {"normal": "hertz", "tangential": "history", "rolling_friction": "off",
         "cohesion": "off"}

OFF_ROLLING = SubModel(slot="rolling_friction", name="off", liggghts_name="off", code=0,
                       description="no rolling resistance", source="")
OFF_COHESION = SubModel(slot="cohesion", name="off", liggghts_name="off", code=0,
                        description="no cohesion", source="")

#: Every sub-model, by slot, in the order of their codes.
MODELS: dict[str, tuple[SubModel, ...]] = {
    "normal": (HERTZ, HOOKE, HERTZ_BRUCHMUELLER, HOOKE_HYSTERESIS),
    "tangential": (HISTORY, NO_HISTORY),
    "rolling_friction": (OFF_ROLLING, CDT, EPSD, EPSD2),
    "cohesion": (OFF_COHESION, SJKR, SJKR2),
}


def names(slot: str) -> tuple[str, ...]:
    return tuple(model.name for model in MODELS[slot])


def model(slot: str, name: str) -> SubModel:
    for candidate in MODELS[slot]:
        if candidate.name == name or candidate.liggghts_name == name:
            return candidate
    raise KeyError(f"{slot} model {name!r}")


def parameters(scope: str | None = None) -> dict[str, Parameter]:
    """Every parameter any sub-model declares (one entry per name), optionally of one scope."""
    found: dict[str, Parameter] = {}
    for models in MODELS.values():
        for sub_model in models:
            for parameter in sub_model.parameters:
                if scope is None or parameter.scope == scope:
                    found.setdefault(parameter.name, parameter)
    return found


# -- the per-pair parameter table of the kernels ------------------------------------------------
# Columns 0-2 are derived from the materials and the restitution (Y*, G*, beta; see
# fragdem.materials.MaterialTable.pair_table); then one column per pair parameter other than the
# restitution, in the order of their first declaration.
PAIR_YOUNGS_EFFECTIVE = 0
PAIR_SHEAR_EFFECTIVE = 1
PAIR_BETA = 2
PAIR_PARAMETER_COLUMNS: dict[str, int] = {
    name: 3 + position for position, name in enumerate(
        name for name in parameters("pair") if name != "restitution")}
PAIR_COLUMNS = 3 + len(PAIR_PARAMETER_COLUMNS)
PAIR_FRICTION = PAIR_PARAMETER_COLUMNS["friction"]
PAIR_ROLLING_FRICTION = PAIR_PARAMETER_COLUMNS["rolling_friction"]
PAIR_ROLLING_VISCOUS_DAMPING = PAIR_PARAMETER_COLUMNS["rolling_viscous_damping"]
PAIR_COHESION_ENERGY_DENSITY = PAIR_PARAMETER_COLUMNS["cohesion_energy_density"]
PAIR_MAX_ELASTIC_STIFFNESS_RATIO = PAIR_PARAMETER_COLUMNS["max_elastic_stiffness_ratio"]
PAIR_ADHESION_STIFFNESS_RATIO = PAIR_PARAMETER_COLUMNS["adhesion_stiffness_ratio"]
PAIR_PLASTICITY_DEPTH = PAIR_PARAMETER_COLUMNS["plasticity_depth"]

# -- the global constants of the kernels --------------------------------------------------------
GLOBAL_PARAMETER_INDEX: dict[str, int] = {
    name: position for position, name in enumerate(parameters("global"))}
GLOBAL_CHARACTERISTIC_VELOCITY = GLOBAL_PARAMETER_INDEX["characteristic_velocity"]


# -- the per-contact history beyond the tangential spring ------------------------------------
# A contact keeps the columns of its normal model, then those of its rolling-friction model
# (ContactModel.contact_history_columns); the kernels read them at these offsets, the rolling
# model's at the normal model's column count (ContactModel.kernel_codes). The kernels write a
# contact's columns out one by one, up to this many.
HISTORY_SLOTS = ("normal", "rolling_friction")
MAX_CONTACT_HISTORY = 4
assert sum(max(model.history_size for model in MODELS[slot])
           for slot in HISTORY_SLOTS) <= MAX_CONTACT_HISTORY
# (the tangential spring has arrays of its own, ``shear``; cohesion keeps no history)
assert all(not model.history for model in MODELS["cohesion"])


def parameter_table_markdown() -> str:
    """The docs table of every sub-model and its parameters (docs/physics.md holds a copy that
    a test compares with this)."""
    rows = ["| slot | model (LIGGGHTS) | parameter | LIGGGHTS name | unit | set per | range |",
            "|---|---|---|---|---|---|---|"]
    where = {"material": "material", "pair": "material pair", "global": "contact model"}
    for slot, models in MODELS.items():
        for sub_model in models:
            if sub_model.name == "off":
                continue
            spelled = (sub_model.name if sub_model.name == sub_model.liggghts_name
                       else f"{sub_model.name} ({sub_model.liggghts_name})")
            listed = sub_model.parameters or (None,)
            for parameter in listed:
                if parameter is None:
                    rows.append(f"| {slot} | `{spelled}` | - | - | - | - | - |")
                    continue
                rows.append(f"| {slot} | `{spelled}` | `{parameter.name}` | "
                            f"`{parameter.liggghts_name}` | {parameter.unit} | "
                            f"{where[parameter.scope]} | {parameter.range_text} |")
    return "\n".join(rows)
