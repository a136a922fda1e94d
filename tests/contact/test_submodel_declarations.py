"""What the sub-model declarations drive: validation (Python API and case files), the case-file
keys with their LIGGGHTS aliases, the "has no effect" warnings, the per-pair table of the
kernels and the docs table (fragdem.contact.submodels.registry)."""
import copy
import re
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import fragdem
from fragdem.contact.submodels import registry
from fragdem.errors import ValidationError
from fragdem.io.case import UnusedSettingWarning, build_simulation, parse_case

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "io"))
from test_case import VALID  # noqa: E402

DOCS = Path(__file__).resolve().parents[2] / "docs"


def two_glass_spheres(**model):
    sim = fragdem.Simulation(timestep=1e-6)
    sim.add_material("glass", density=2500.0, youngs_modulus=1e7, poissons_ratio=0.3)
    sim.add_material("steel", density=7800.0, youngs_modulus=2e7, poissons_ratio=0.3)
    sim.contact_model = fragdem.ContactModel(**model)
    sim.add_particles([[0, 0, 0], [2.5e-3, 0, 0]], 1e-3, "glass")
    return sim


# -- the Python API ----------------------------------------------------------------------------
def test_unknown_model_names_the_slot_and_the_choices():
    with pytest.raises(ValidationError, match=r"contact_model\.rolling_friction = 'epsd3'.*"
                                              r"'cdt', 'epsd', 'epsd2'"):
        fragdem.ContactModel(rolling_friction="epsd3")
    with pytest.raises(ValidationError, match=r"contact_model\.cohesion = 'jkr'"):
        fragdem.ContactModel(cohesion="jkr")


def test_hooke_needs_a_positive_characteristic_velocity():
    with pytest.raises(ValidationError, match=r"contact_model\.characteristic_velocity is "
                                              r"missing: 'hooke' needs it .*m/s"):
        fragdem.ContactModel(normal="hooke")
    with pytest.raises(ValidationError, match=r"contact_model\.characteristic_velocity = -1\.0 "
                                              r"is out of range: must be > 0"):
        fragdem.ContactModel(normal="hooke", characteristic_velocity=-1.0)
    model = fragdem.ContactModel(normal="hooke", characteristic_velocity=2.0)
    assert model.kernel_constants[registry.GLOBAL_CHARACTERISTIC_VELOCITY] == 2.0
    assert model.kernel_codes.tolist() == [1, 0, 0, 0, 0]


@pytest.mark.parametrize("key, value, allowed", [
    ("rolling_friction", -0.1, "must be >= 0"), ("rolling_viscous_damping", -1.0, "must be >= 0"),
    ("cohesion_energy_density", float("nan"), "must be a finite number"),
    ("restitution", 0.0, r"must be in \(0, 1\]"), ("friction", True, "is not a number"),
    ("max_elastic_stiffness_ratio", 1.0, r"must be in \(1, inf\)"),
    ("adhesion_stiffness_ratio", -0.2, "must be >= 0"),
    ("plasticity_depth", 0.0, "must be > 0")])
def test_pair_parameters_are_checked_against_their_declared_range(key, value, allowed):
    sim = two_glass_spheres()
    parameters = dict(restitution=0.5, friction=0.5)
    parameters[key] = value
    with pytest.raises(ValidationError, match=rf"interaction \('glass', 'steel'\): {key} = "
                                              rf".*{allowed}"):
        sim.set_interaction("glass", "steel", **parameters)


def test_hooke_hysteresis_keeps_its_largest_overlap_before_the_rolling_spring():
    model = fragdem.ContactModel(normal="hooke/hysteresis", characteristic_velocity=2.0)
    assert model.contact_history_columns == ("max_overlap",)
    assert model.contact_history_reverses.tolist() == [False]
    assert model.kernel_codes.tolist() == [3, 0, 0, 0, 1]
    assert fragdem.ContactModel(rolling_friction="epsd").contact_history_columns == (
        "rolling_torque_x", "rolling_torque_y", "rolling_torque_z")
    with pytest.raises(ValidationError, match=r"contact_model\.characteristic_velocity is "
                                              r"missing: 'hooke/hysteresis' needs it"):
        fragdem.ContactModel(normal="hooke/hysteresis")
    with pytest.raises(ValidationError, match=r"contact_model\.rolling_friction = 'epsd2' with "
                                              r"normal = 'hooke/hysteresis' is not supported"):
        fragdem.ContactModel(normal="hooke/hysteresis", characteristic_velocity=2.0,
                     rolling_friction="epsd2")


def test_an_unknown_pair_parameter_suggests_the_close_name():
    sim = two_glass_spheres()
    with pytest.raises(ValidationError, match=r"unknown parameter 'rolling_frictoin'.*"
                                              r"did you mean 'rolling_friction'"):
        sim.set_interaction("glass", "glass", restitution=0.5, friction=0.5,
                            rolling_frictoin=0.1)


@pytest.mark.parametrize("model, missing", [
    (dict(rolling_friction="epsd2"), "rolling_friction"),
    (dict(rolling_friction="epsd"), "rolling_viscous_damping"),
    (dict(cohesion="sjkr2"), "cohesion_energy_density"),
    (dict(normal="hooke/hysteresis", characteristic_velocity=1.0), "adhesion_stiffness_ratio")])
def test_a_run_refuses_a_pair_without_a_parameter_its_models_read(model, missing):
    sim = two_glass_spheres(**model)
    given = {"rolling_friction": 0.1, "rolling_viscous_damping": 0.2,
             "cohesion_energy_density": 1e4, "max_elastic_stiffness_ratio": 2.0,
             "adhesion_stiffness_ratio": 0.2, "plasticity_depth": 0.05}
    given.pop(missing)
    sim.set_interaction("glass", "glass", restitution=0.5, friction=0.5, **given)
    with pytest.raises(ValidationError, match=rf"interaction \('glass', 'glass'\) lacks "
                                              rf"'{missing}', which .* needs"):
        sim.run(1, progress=False)


def test_the_pair_table_has_a_column_per_declared_pair_parameter():
    sim = two_glass_spheres()
    sim.set_interaction("glass", "glass", restitution=0.5, friction=0.4, rolling_friction=0.07,
                        cohesion_energy_density=3e4)
    table = sim.pair_table()
    assert table.shape[2] == registry.PAIR_COLUMNS == 10
    glass = sim.materials.index("glass")
    assert table[glass, glass, registry.PAIR_FRICTION] == 0.4
    assert table[glass, glass, registry.PAIR_ROLLING_FRICTION] == 0.07
    assert table[glass, glass, registry.PAIR_COHESION_ENERGY_DENSITY] == 3e4
    assert np.isnan(table[glass, glass, registry.PAIR_ROLLING_VISCOUS_DAMPING])   # not given


def test_every_declared_model_is_reachable_by_name_and_code():
    for slot, models in registry.MODELS.items():
        codes = [model.code for model in models if model.fragmentation is None]
        assert len(set(codes)) == len(codes), slot   # (bruchmueller shares hertz's code)
        for model in models:
            assert registry.model(slot, model.name) is model
            assert registry.model(slot, model.liggghts_name) is model
            assert model.slot == slot


# -- case files --------------------------------------------------------------------------------
def case_with(contact, **interaction):
    document = copy.deepcopy(VALID)
    document["contact_model"].update(contact)
    for entry in document["interactions"]:
        entry.update(interaction)
    return document


def test_case_files_take_the_sub_models_and_the_liggghts_spellings():
    document = case_with({"rolling_friction": "epsd", "cohesion": "sjkr2"},
                         coefficientRollingFriction=0.05,
                         coefficientRollingViscousDamping=0.3, cohesionEnergyDensity=2e4)
    sim, _ = build_simulation(parse_case(document), with_outputs=False)
    assert (sim.contact_model.rolling_friction, sim.contact_model.cohesion) == ("epsd", "sjkr2")
    interaction = sim.materials.interaction("glass", "steel")
    assert interaction.extra == {"rolling_friction": 0.05, "rolling_viscous_damping": 0.3,
                                 "cohesion_energy_density": 2e4}
    hooke = case_with({"normal": "hooke", "characteristicVelocity": 1.5})
    sim, _ = build_simulation(parse_case(hooke), with_outputs=False)
    assert sim.contact_model.characteristic_velocity == 1.5


def test_a_case_without_a_needed_pair_parameter_names_the_entry_and_the_key():
    document = case_with({"rolling_friction": "cdt"}, rolling_friction=0.05)
    del document["interactions"][1]["rolling_friction"]
    with pytest.raises(ValidationError, match=r"interactions\[1\]\.rolling_friction is "
                                              r"required: rolling_friction = 'cdt' needs it "
                                              r"for the pair \['glass', 'steel'\]"):
        parse_case(document)


def test_a_parameter_out_of_its_range_in_a_case_names_the_key_and_the_range():
    document = case_with({"cohesion": "sjkr"}, cohesion_energy_density=-5.0)
    with pytest.raises(ValidationError, match=r"interactions\[0\]\.cohesion_energy_density = "
                                              r"-5\.0.*>= 0"):
        parse_case(document)


def test_parameters_no_chosen_model_reads_have_no_effect():
    document = case_with({"characteristic_velocity": 1.0}, rolling_friction=0.05)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        build_simulation(parse_case(document), with_outputs=False)
    messages = [str(w.message) for w in caught if issubclass(w.category, UnusedSettingWarning)]
    assert "contact_model.characteristic_velocity has no effect: no chosen sub-model reads it " \
           "(normal = 'hertz', tangential = 'history', rolling_friction = 'off', cohesion = " \
           "'off')" in messages
    assert sum("interactions[" in message and ".rolling_friction has no effect" in message
               for message in messages) == 3


# -- the docs ----------------------------------------------------------------------------------
def test_the_docs_table_is_the_one_the_declarations_make():
    text = (DOCS / "physics.md").read_text()
    table = re.search(r"<!-- sub-model table: begin -->\n(.*?)\n<!-- sub-model table: end -->",
                      text, re.S)
    assert table, "docs/physics.md has lost its sub-model table"
    assert table.group(1) == registry.parameter_table_markdown()
