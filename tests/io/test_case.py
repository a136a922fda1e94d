"""Case files: validation with key paths, building, round trips, and a fuzz test."""
import copy
import math
import tomllib
import warnings

import numba
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import fragdem
from fragdem.errors import ValidationError
from fragdem.io import case as case_module
from fragdem.io.case import (CaseModel, ContactModelSection, build_simulation, dump_toml,
                             load_case, parse_case)
from fragdem.io.particle_table import write_particle_table
from fragdem.io.thermo import read_thermo

VALID_TOML = """
[simulation]
timestep = 1e-5
gravity = [0.0, 0.0, -9.81]
steps = 30
skin = 2e-4
on_leave = "remove"

[contact_model]
normal = "hertz"
limit_force = false

[[materials]]
name = "glass"
density = 2500
youngs_modulus = 1e7
poissons_ratio = 0.3

[[materials]]
name = "steel"
density = 7850
youngs_modulus = 2e11
poissons_ratio = 0.3

[[interactions]]
materials = ["glass", "glass"]
restitution = 0.5
friction = 0.5

[[interactions]]
materials = ["glass", "steel"]
restitution = 0.6
friction = 0.4

[[interactions]]
materials = ["steel", "steel"]
restitution = 0.5
friction = 0.5

[[walls]]
type = "box"
lower = [0.0, 0.0, 0.0]
upper = [0.02, 0.02, 0.04]
material = "steel"
open_top = true

[[walls]]
type = "plane"
point = [0.0, 0.0, 0.05]
normal = [0.0, 0.0, -1.0]
material = "steel"
name = "lid"

[[particles]]
material = "glass"
positions = [[0.01, 0.01, 0.002], [0.01, 0.01, 0.0045]]
radius = 1e-3

[[particles]]
material = "glass"
velocity = [0.0, 0.0, -0.2]

[particles.insert]
count = 20
seed = 3
region = { type = "box", lower = [0.0, 0.0, 0.006], upper = [0.02, 0.02, 0.03] }
distribution = { kind = "monodisperse", diameter = 2e-3 }

[output]
vtk_every = 10
thermo_every = 5
"""

VALID = tomllib.loads(VALID_TOML)


def valid():
    return copy.deepcopy(VALID)


def error_of(document, base_dir="."):
    """The ValidationError message of parsing + building ``document`` (which must fail)."""
    with pytest.raises(ValidationError) as caught:
        build_simulation(parse_case(document, base_dir=base_dir), with_outputs=False)
    return str(caught.value)


# -- valid cases ----------------------------------------------------------------------------------


def test_valid_case_builds_runs_and_writes_outputs(tmp_path):
    path = tmp_path / "case.toml"
    path.write_text(VALID_TOML)
    case = load_case(path)
    assert case.source == path and case.base_dir == tmp_path
    assert case.steps == 30
    out = tmp_path / "out"
    sim, steps = build_simulation(case, output_dir=out)
    assert steps == 30
    assert sim.particles.count == 22
    assert len(sim.walls) == 6
    assert sim.materials.names == ["glass", "steel"]
    assert sim.materials.interaction("glass", "steel").restitution == 0.6
    # the inserted group avoids the two given spheres and got the group velocity
    positions, radii = sim.particles.positions, sim.particles.radii
    distance = np.linalg.norm(positions[:, None] - positions[None], axis=2)
    np.fill_diagonal(distance, np.inf)
    assert np.all(distance >= radii[:, None] + radii[None] - 1e-12)
    np.testing.assert_array_equal(sim.particles.velocities[2:], [[0.0, 0.0, -0.2]] * 20)
    sim.run(steps, progress=False)
    assert sim.step == 30
    thermo = read_thermo(out / "thermo.csv")
    assert thermo["step"].tolist() == [0, 5, 10, 15, 20, 25, 30]
    assert (out / "vtk" / "particles.pvd").is_file()
    assert len(list((out / "vtk").glob("particles_*.vtu"))) == 4
    # the copy of the case reads back to the same case (with the output folder actually used)
    copy_of_case = load_case(out / "case.toml")
    assert copy_of_case.model.output.directory == str(out)
    assert copy_of_case.model.model_copy(update={"output": case.model.output}) == case.model


def test_duration_gives_steps_and_overrides():
    document = valid()
    del document["simulation"]["steps"]
    document["simulation"]["duration"] = 2.4e-4
    case = parse_case(document)
    assert case.steps == 24
    changed = case.with_overrides(steps=7, threads=1, output_directory="elsewhere")
    assert changed.steps == 7 and changed.model.simulation.duration is None
    assert changed.model.simulation.threads == 1
    assert changed.model.output.directory == "elsewhere"
    assert case.steps == 24  # the original is unchanged


def test_to_toml_round_trip():
    case = parse_case(VALID_TOML)
    text = case.to_toml()
    assert parse_case(text).model == case.model
    assert parse_case(tomllib.loads(dump_toml(case.to_dict()))).model == case.model


def test_defaults_and_optional_sections():
    document = valid()
    for key in ("contact_model", "output", "walls"):
        document.pop(key)
    document["particles"] = [document["particles"][0]]
    document["interactions"] = [document["interactions"][0]]
    case = parse_case(document)
    assert case.model.contact_model.model_dump() == {
        name: getattr(fragdem.ContactModel(), name) for name in fragdem.ContactModel.field_names()}
    assert case.model.output.directory == "fragdem_output"
    assert case.model.output.vtk_every == 1000 and case.model.output.thermo_every == 100
    sim, _ = build_simulation(case, with_outputs=False)
    assert sim.particles.count == 2


def test_contact_model_section_has_every_contact_model_field():
    assert list(ContactModelSection.model_fields) == fragdem.ContactModel.field_names()


def test_aliases_are_accepted():
    document = valid()
    glass = document["materials"][0]
    glass["youngsModulus"] = glass.pop("youngs_modulus")
    glass["poissonsRatio"] = glass.pop("poissons_ratio")
    glass.update(breakageE0timesD=0.5, breakageProbabilityParam=0.2, breakageSizeParam=1.0,
                 energyDissipationCoeff=0.3)
    interaction = document["interactions"][1]
    interaction["coefficientRestitution"] = interaction.pop("restitution")
    interaction["coefficientFriction"] = interaction.pop("friction")
    document["contact_model"] = {"limitForce": True, "tangentialDamping": False,
                                 "unresolvedFragmentation": True}
    case = parse_case(document)
    material = case.model.materials[0]
    assert (material.youngs_modulus, material.poissons_ratio) == (1e7, 0.3)
    assert (material.breakage_e0_times_d, material.breakage_probability_param,
            material.breakage_size_param, material.energy_dissipation_coeff) == (0.5, 0.2, 1.0,
                                                                                  0.3)
    assert case.model.interactions[1].restitution == 0.6
    assert case.model.interactions[1].friction == 0.4
    model = case.model.contact_model
    assert model.limit_force and not model.tangential_damping and model.unresolved_fragmentation
    # the canonical names are written back
    assert "youngs_modulus" in case.to_toml() and "youngsModulus" not in case.to_toml()
    sim, _ = build_simulation(case, with_outputs=False)
    assert sim.materials["glass"].breakage_e0_times_d == 0.5
    assert sim.contact_model.limit_force is True


def test_particle_table_group_relative_to_case_folder(tmp_path):
    folder = tmp_path / "cases"
    folder.mkdir()
    write_particle_table(folder / "bed.csv", {
        "positions": [[0.005, 0.005, 0.002], [0.015, 0.005, 0.002]], "radius": [1e-3, 1.5e-3],
        "velocities": [[0, 0, 1.0], [0, 0, 2.0]], "material": ["glass", "glass"]})
    document = valid()
    document["particles"][0] = {"file": "bed.csv"}
    (folder / "case.toml").write_text(dump_toml(document))
    sim, _ = build_simulation(load_case(folder / "case.toml"), with_outputs=False)
    assert sim.particles.count == 22
    np.testing.assert_array_equal(sim.particles.radii[:2], [1e-3, 1.5e-3])
    np.testing.assert_array_equal(sim.particles.velocities[:2, 2], [1.0, 2.0])
    # a group material that contradicts the table's column is refused
    document["particles"][0] = {"file": "bed.csv", "material": "steel"}
    message = error_of(document, base_dir=folder)
    assert "particles[0].file = 'bed.csv'" in message and "'glass'" in message
    document["particles"][0] = {"file": "missing.csv", "material": "glass"}
    assert "particles[0].file = 'missing.csv'" in error_of(document, base_dir=folder)


def test_default_case_is_valid():
    from fragdem.cli import default_case_text
    case = parse_case(default_case_text())
    # the built-in demo breaks particles (model hertz/fragmentation/bruchmueller)
    assert case.model.contact_model.normal == "hertz/fragmentation/bruchmueller"
    assert case.model.materials[0].breakage_e0_times_d is not None
    assert 100 <= case.model.particles[0].insert.count <= 2000
    assert case.steps == 25000
    simulation, steps = build_simulation(case, with_outputs=False)
    assert simulation.contact_model.fragmentation and steps == 25000


# -- errors ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("where, key, suggestion", [
    ((), "materail", "materials"),
    (("simulation",), "timestpe", "timestep"),
    (("materials", 0), "youngs_modulos", "youngs_modulus"),
    (("materials", 1), "densty", "density"),
    (("walls", 0), "open_tpo", "open_top"),
    (("particles", 1, "insert"), "cont", "count"),
    (("particles", 1, "insert", "region"), "uper", "upper"),
    (("output",), "vtk_evry", "vtk_every"),
    (("contact_model",), "limitForse", "limitForce"),
])
def test_unknown_key_names_path_and_suggestion(where, key, suggestion):
    document = valid()
    target = document
    for part in where:
        target = target[part]
    target[key] = 1
    path = "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in where).lstrip(".")
    message = error_of(document)
    expected = f"{path}.{key}" if path else key
    assert message.startswith(expected)
    assert "not a known key" in message
    assert f"did you mean {suggestion!r}" in message


def test_unknown_distribution_key_suggests():
    document = valid()
    document["particles"][1]["insert"]["distribution"] = {"kind": "monodisperse", "diamter": 1e-3}
    message = error_of(document)
    assert "particles[1].insert.distribution" in message and "'diameter'" in message


def set_value(document, path, value):
    target = document
    for part in path[:-1]:
        target = target[part]
    target[path[-1]] = value


@pytest.mark.parametrize("path, value, expected", [
    (("simulation", "timestep"), 0.0, "simulation.timestep = 0.0 is out of range: must be > 0"),
    (("simulation", "timestep"), math.inf, "simulation.timestep = inf must be a finite number"),
    (("simulation", "steps"), -1, "simulation.steps = -1 is out of range: must be >= 0"),
    (("materials", 0, "youngs_modulus"), -1e7,
     "materials[0].youngs_modulus = -10000000.0 is out of range: must be > 0"),
    (("materials", 1, "poissons_ratio"), 0.55,
     "materials[1].poissons_ratio = 0.55 is out of range: must be in (-1, 0.5]"),
    (("interactions", 1, "restitution"), 1.5,
     "interactions[1].restitution = 1.5 is out of range: must be in (0, 1]"),
    (("interactions", 0, "friction"), -0.1,
     "interactions[0].friction = -0.1 is out of range: must be >= 0"),
    (("particles", 0, "radius"), 0, "particles[0].radius = 0 is out of range: must be > 0"),
    (("particles", 1, "insert", "volume_fraction"), 0.7,
     "particles[1].insert.volume_fraction = 0.7 is out of range: must be in (0, 0.6)"),
    (("output", "thermo_every"), -5, "output.thermo_every = -5 is out of range: must be >= 0"),
    (("contact_model", "growth_rate"), 2.0,
     "contact_model.growth_rate = 2.0 is out of range: must be in (0, 1]"),
    (("simulation", "on_leave"), "remov",
     "simulation.on_leave = 'remov' is not allowed: choose one of ['remove', 'error'] "
     "(did you mean 'remove'?)"),
    (("walls", 0, "type"), "bx", "walls[0].type = 'bx' is not allowed: choose one of "
                                 "['plane', 'box', 'cylinder']"),
    (("simulation", "gravity"), [0.0, -9.81],
     "simulation.gravity = [0.0, -9.81] has 2 items: must have exactly 3"),
    (("walls", 1, "normal"), [0.0, 0.0, 0.0], "walls[1].normal = [0.0, 0.0, 0.0] must be a "
                                              "non-zero vector"),
    (("walls", 0, "upper"), [0.02, 0.0, 0.04], "walls[0].upper = [0.02, 0.0, 0.04] is out of "
                                               "range"),
])
def test_out_of_range_names_key_path_value_and_allowed(path, value, expected):
    document = valid()
    set_value(document, path, value)
    assert expected in error_of(document)


@pytest.mark.parametrize("path, value, expected", [
    (("simulation", "steps"), 30.0, "simulation.steps = 30.0 must be an integer >= 0"),
    (("simulation", "steps"), True, "simulation.steps = true must be an integer >= 0"),
    (("simulation", "threads"), "2", "simulation.threads = '2' must be an integer >= 1"),
    (("simulation", "timestep"), "1e-5", "simulation.timestep = '1e-5' must be a number > 0"),
    (("simulation", "timestep"), True, "simulation.timestep = true must be a number > 0"),
    (("walls", 0, "open_top"), 1, "walls[0].open_top = 1 must be true or false"),
    (("contact_model", "limit_force"), "yes",
     "contact_model.limit_force = 'yes' must be true or false"),
    (("simulation", "gravity"), [0, 0, "down"], "simulation.gravity[2] = 'down' must be a number"),
    (("materials", 0, "name"), 5, "materials[0].name = 5 must be a text string"),
    (("materials",), {"name": "glass"}, "materials = {'name': 'glass'} must be a list of tables"),
    (("output",), 3, "output = 3 must be a table"),
    (("particles", 1, "insert", "distribution"), "monodisperse",
     "particles[1].insert.distribution = 'monodisperse' must be a table"),
])
def test_wrong_types_are_refused(path, value, expected):
    document = valid()
    set_value(document, path, value)
    assert expected in error_of(document)


def test_missing_interaction_pair_is_named():
    document = valid()
    del document["interactions"][1]
    message = error_of(document)
    assert "('glass', 'steel') is missing" in message
    assert 'materials = ["glass", "steel"]' in message
    document = valid()
    del document["interactions"][2]  # steel-steel: walls are steel
    assert "('steel', 'steel') is missing" in error_of(document)


@pytest.mark.parametrize("path, expected", [
    (("interactions", 1, "materials", 1), "interactions[1].materials[1] = 'steal'"),
    (("walls", 0, "material"), "walls[0].material = 'steal'"),
    (("particles", 1, "material"), "particles[1].material = 'steal'"),
])
def test_unknown_material_suggests_the_closest(path, expected):
    document = valid()
    set_value(document, path, "steal")
    message = error_of(document)
    assert expected in message and "is not a defined material" in message
    assert "did you mean 'steel'?" in message


def test_steps_and_duration():
    document = valid()
    document["simulation"]["duration"] = 0.1
    message = error_of(document)
    assert "simulation.duration = 0.1 and simulation.steps = 30 are both given" in message
    del document["simulation"]["duration"], document["simulation"]["steps"]
    assert "simulation.steps is required" in error_of(document)
    document["simulation"]["duration"] = 1e300
    document["simulation"]["timestep"] = 1e-300
    assert "simulation.duration" in error_of(document)


def test_required_keys_and_group_kinds():
    document = valid()
    del document["materials"][0]["density"]
    assert "materials[0].density is required" in error_of(document)
    document = valid()
    document["particles"][0]["insert"] = document["particles"][1]["insert"]
    assert "particles[0]: give exactly one of file" in error_of(document)
    document = valid()
    document["particles"][1]["radius"] = 1e-3
    assert "particles[1].radius is not allowed with insert" in error_of(document)
    document = valid()
    document["particles"][0]["radii"] = [1e-3]
    assert "particles[0]: give exactly one of radius" in error_of(document)
    del document["particles"][0]["radius"]
    assert "particles[0].radii has 1 values: must have one per position (2)" in error_of(document)
    document = valid()
    document["walls"][1]["lower"] = [0, 0, 0]
    assert "walls[1].lower is not allowed for type = 'plane'" in error_of(document)
    document = valid()
    del document["walls"][0]["upper"]
    assert "walls[0].upper is required for type = 'box'" in error_of(document)
    document = valid()
    document["particles"][1]["insert"]["region"] = {"type": "cylinder", "base_center": [0, 0, 0],
                                                    "axis": "w", "radius": 1, "height": 1}
    assert "particles[1].insert.region.axis = 'w' is not allowed: choose one of ['x', 'y', 'z']" \
        in error_of(document)


def test_both_names_of_one_key_are_refused():
    document = valid()
    document["materials"][0]["youngsModulus"] = 1e7
    assert "materials[0].youngsModulus is given twice" in error_of(document)


def test_duplicates_are_refused():
    document = valid()
    document["materials"][1]["name"] = "glass"
    assert "materials[1].name = 'glass' is already defined" in error_of(document)
    document = valid()
    document["interactions"][2]["materials"] = ["steel", "glass"]
    assert "interactions[2].materials = ['steel', 'glass'] repeats interactions[1]" \
        in error_of(document)


def test_inserted_particles_keep_off_a_plane_that_cuts_the_region():
    # a tilted ceiling through the insertion region: the inserted spheres avoid it (they would
    # otherwise overlap it or lie behind it, and the initial-state check would refuse the case)
    point, normal = np.array([0.0, 0.0, 0.024]), np.array([-0.3, 0.0, -1.0])
    document = valid()
    document["walls"].append({"type": "plane", "point": point.tolist(),
                              "normal": normal.tolist(), "material": "steel", "name": "ceiling"})
    sim, _ = build_simulation(parse_case(document), with_outputs=False)
    normal /= np.linalg.norm(normal)
    inserted = sim.particles.positions[2:]
    assert inserted.shape[0] == 20
    assert np.all((inserted - point) @ normal - sim.particles.radii[2:] >= 0.0)
    # without the plane, some of the same spheres would have been placed where it is
    plain, _ = build_simulation(parse_case(valid()), with_outputs=False)
    assert np.any((plain.particles.positions[2:] - point) @ normal
                  - plain.particles.radii[2:] < 0.0)


def test_build_finds_overlaps_walls_and_insertion_failures():
    document = valid()
    document["particles"][0]["positions"][1] = [0.01, 0.01, 0.0025]
    assert "overlap" in error_of(document)
    document = valid()
    document["particles"][0]["positions"][0] = [0.01, 0.01, 0.0002]
    assert "wall" in error_of(document)
    document = valid()
    document["particles"][1]["insert"]["count"] = 5000
    message = error_of(document)
    assert message.startswith("particles[1].insert: fill_region placed")
    document = valid()
    document["particles"][1]["insert"]["count"] = 10 ** 9
    assert "particles[1].insert.count = 1000000000 is out of range" in error_of(document)
    document = valid()
    document["domain"] = {"lower": [0, 0, 0], "upper": [0.02, 0.02, 0.0055]}
    assert "particles[1]: 20 particles lie outside the domain" in error_of(document)


def test_several_problems_are_listed():
    document = valid()
    document["simulation"]["timestep"] = -1.0
    document["materials"][0]["density"] = "heavy"
    message = error_of(document)
    assert message.startswith("2 problems:")
    assert "simulation.timestep = -1.0" in message and "materials[0].density = 'heavy'" in message


def test_load_case_errors_name_the_file(tmp_path):
    with pytest.raises(ValidationError, match="does not exist"):
        load_case(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[simulation\ntimestep = 1")
    with pytest.raises(ValidationError, match="bad.toml: invalid TOML"):
        load_case(bad)
    bad.write_bytes(b"\xff\xfe[simulation]")
    with pytest.raises(ValidationError, match="not UTF-8"):
        load_case(bad)
    bad.write_text(VALID_TOML.replace("density = 2500", "density = -2500"))
    with pytest.raises(ValidationError, match=r"bad.toml: materials\[0\].density = -2500"):
        load_case(bad)
    with pytest.raises(ValidationError, match="must be TOML text or a mapping"):
        parse_case(42)
    with pytest.raises(ValidationError, match="must be a fragdem.io.case.Case"):
        build_simulation({"simulation": {}})


# -- fuzz -----------------------------------------------------------------------------------------


def _model_keys():
    keys = set()
    for model in (CaseModel, *(case_module.__dict__[name] for name in dir(case_module)
                               if name.endswith("Section"))):
        keys.update(case_module._keys_of(model))
    return sorted(keys)


KEYS = _model_keys() + ["kind", "diameter", "median", "sigma", "basis", "mean", "std",
                        "min_diameter", "max_diameter", "diameters", "fractions"]
WORDS = ["glass", "steel", "plane", "box", "cylinder", "x", "z", "monodisperse", "lognormal",
         "uniform", "normal", "discrete", "remove", "error", "hertz", "history", "mass", "lump",
         "bed.csv", "", "nope.csv"]

leaves = st.one_of(
    st.booleans(),
    st.integers(-3, 40),
    st.sampled_from([0, 1, 2, 3, -1, 2 ** 63 - 1, 10 ** 30, 30000]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-0.05, 0.05),
    st.sampled_from([1e-3, 2e-3, 1e-5, 0.3, 0.5, 1e7, 1e-300, 1e300, 5e-324]),
    st.sampled_from(WORDS),
    st.text(max_size=5),
    st.dates(),
)
values = st.recursive(
    leaves,
    lambda children: st.lists(children, max_size=4)
    | st.dictionaries(st.sampled_from(KEYS) | st.text(max_size=4), children, max_size=4),
    max_leaves=10)
random_documents = st.dictionaries(
    st.sampled_from(["simulation", "domain", "contact_model", "materials", "interactions",
                     "walls", "particles", "output"]) | st.sampled_from(KEYS),
    values, max_size=8)


def _slots(node):
    """(container, key) of every value inside a document."""
    items = node.items() if isinstance(node, dict) else enumerate(node)
    for key, value in list(items):
        yield node, key
        if isinstance(value, (dict, list)) and value:
            yield from _slots(value)


@st.composite
def mutated_cases(draw):
    """A valid case (with a particle table group too) with 1-3 random edits, most of them small
    so that many still reach the build stage."""
    document = valid()
    document["particles"].append({"file": "bed.csv"})
    for _ in range(draw(st.integers(1, 3))):
        slots = list(_slots(document))
        if not slots:
            break
        container, key = draw(st.sampled_from(slots))
        action = draw(st.sampled_from(["scale", "scale", "scale", "leaf", "leaf", "value",
                                       "delete", "add", "rename"]))
        current = container[key]
        numeric = isinstance(current, (int, float)) and not isinstance(current, bool)
        if action == "scale" and numeric:
            container[key] = current * draw(st.sampled_from([-1, 0, 0.5, 2, 10, 1e3, 1e-3,
                                                             1e30, 1e-30]))
        elif action in ("scale", "leaf"):
            container[key] = draw(leaves)
        elif action == "value":
            container[key] = draw(values)
        elif action == "delete":
            del container[key]
        elif action == "add" and isinstance(container, dict):
            container[draw(st.sampled_from(KEYS) | st.text(max_size=4))] = draw(values)
        elif action == "add":
            container.append(copy.deepcopy(draw(st.sampled_from(container))))
        elif action == "rename" and isinstance(container, dict):
            container[draw(st.sampled_from(KEYS))] = container.pop(key)
    return document


@pytest.fixture(scope="module")
def table_folder(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fuzz")
    write_particle_table(folder / "bed.csv", {"positions": [[0.005, 0.005, 0.002]],
                                              "radius": [1e-3], "material": ["glass"]})
    return folder


@settings(max_examples=200, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(document=st.one_of(mutated_cases(), mutated_cases(), random_documents))
def test_fuzz_only_validation_errors(document, table_folder):
    threads = numba.get_num_threads()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                case = parse_case(document, base_dir=table_folder)
                build_simulation(case, with_outputs=False)
            except ValidationError as error:
                assert str(error)
    finally:
        numba.set_num_threads(threads)  # a case may set simulation.threads


@settings(max_examples=100, deadline=None)
@given(text=st.text(max_size=60) | st.integers(0, len(VALID_TOML)).map(lambda n: VALID_TOML[:n]))
def test_fuzz_text_only_validation_errors(text):
    try:
        parse_case(text)
    except ValidationError as error:
        assert str(error)


def test_feed_in_a_case_file_inserts_during_the_run():
    from fragdem.feed import Feed
    text = """
[simulation]
timestep = 1e-5
gravity = [0.0, 0.0, -9.81]
steps = 1000
[[materials]]
name = "glass"
density = 2500.0
youngs_modulus = 1e7
poissons_ratio = 0.3
[[interactions]]
materials = ["glass", "glass"]
restitution = 0.5
friction = 0.5
[[walls]]
type = "box"
lower = [0.0, 0.0, 0.0]
upper = [0.04, 0.04, 0.2]
material = "glass"
open_top = true
[[particles]]
material = "glass"
positions = [[0.02, 0.02, 0.001]]
radius = 1e-3
[[feeds]]
material = "glass"
particle_rate = 10000.0
velocity = [0.0, 0.0, -1.0]
every = 50
[feeds.region]
type = "box"
lower = [0.002, 0.002, 0.15]
upper = [0.038, 0.038, 0.19]
[feeds.distribution]
kind = "monodisperse"
diameter = 2e-3
"""
    simulation, steps = build_simulation(parse_case(text), with_outputs=False)
    feeds = [op for op in simulation.operations if isinstance(op, Feed)]
    assert len(feeds) == 1
    simulation.run(steps)
    # packets of 5 at steps 0, 50, ..., 1000 (the first at the start, as LIGGGHTS)
    assert simulation.particles.count == 1 + feeds[0].inserted_count == 1 + 105
    with pytest.raises(fragdem.ValidationError, match="feeds\\[0\\]"):
        parse_case(text.replace("particle_rate = 10000.0", "particle_rate = 1.0\nmass_rate = 1.0"))
    with pytest.raises(fragdem.ValidationError, match="feeds\\[0\\].material"):
        parse_case(text.replace('[[feeds]]\nmaterial = "glass"', '[[feeds]]\nmaterial = "glas"'))


def test_sort_every_reaches_the_simulation_and_is_validated():
    data = tomllib.loads(VALID_TOML)
    data["simulation"]["sort_every"] = 250
    sim, _ = build_simulation(parse_case(data), with_outputs=False)
    assert sim.sort_every == 250
    data["simulation"]["sort_every"] = -1
    with pytest.raises(ValidationError, match="simulation.sort_every"):
        parse_case(data)


def test_rebalance_threshold_reaches_the_simulation_and_is_validated():
    data = tomllib.loads(VALID_TOML)
    sim, _ = build_simulation(parse_case(data), with_outputs=False)
    assert sim.rebalance_threshold == 1.1   # (the default)
    data["simulation"]["rebalance_threshold"] = 1.25
    sim, _ = build_simulation(parse_case(data), with_outputs=False)
    assert sim.rebalance_threshold == 1.25
    data["simulation"]["rebalance_threshold"] = 0.5
    with pytest.raises(ValidationError, match="simulation.rebalance_threshold"):
        parse_case(data)


@pytest.mark.parametrize("contact, material, expected", [
    ({"normal": "hertz", "max_fragments": 8}, {}, ["contact_model.max_fragments"]),
    ({"normal": "hertz"}, {"breakage_e0_times_d": 1e-6, "breakage_probability_param": 1e5,
                           "breakage_size_param": 40.0},
     ["materials[0].breakage_e0_times_d", "materials[0].breakage_probability_param",
      "materials[0].breakage_size_param"]),
    ({"normal": "hertz/fragmentation/bruchmueller", "unresolved_fragmentation": True,
      "fines": "ledger"}, {}, ["contact_model.fines"]),
    ({"normal": "hertz/fragmentation/bruchmueller", "fragment_size_classes": 4},
     {"energy_dissipation_coeff": 0.5},
     ["contact_model.fragment_size_classes", "materials[0].energy_dissipation_coeff"]),
    ({"normal": "hertz/fragmentation/bruchmueller", "max_fragments": 8}, {}, []),
    # a key at its default value changes nothing and is not warned about
    ({"normal": "hertz", "max_fragments": 50}, {}, []),
])
def test_keys_the_model_does_not_use_are_warned_about(contact, material, expected):
    """A key set in the file that the chosen model ignores gives a warning that names it."""
    document = valid()
    document["contact_model"] = contact
    document["materials"][0].update(material)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        build_simulation(parse_case(document), with_outputs=False)
    unused = [str(w.message) for w in caught
              if issubclass(w.category, case_module.UnusedSettingWarning)]
    assert [message.split(" has no effect")[0] for message in unused] == expected


SHORTFALL_CASE = """
[simulation]
timestep = 1e-5
steps = 0
[[materials]]
name = "glass"
density = 2500.0
youngs_modulus = 1e7
poissons_ratio = 0.3
[[interactions]]
materials = ["glass", "glass"]
restitution = 0.5
friction = 0.5
[[particles]]
material = "glass"
[particles.insert]
count = 400
seed = 3
region = {type = "box", lower = [0.0, 0.0, 0.0], upper = [0.02, 0.02, 0.02]}
distribution = {kind = "monodisperse", diameter = 0.004}
"""


def test_an_insert_that_does_not_fit_is_refused_or_warned_about_with_its_counts():
    """400 spheres of 4 mm cannot fit a 2 cm cube (a solid fraction of 1.7): by default the
    case is refused; with on_shortfall = "warn" what fits is inserted, as LIGGGHTS does, and a
    warning names the group and both counts."""
    from fragdem.io.case import InsertionShortfallWarning
    with pytest.raises(fragdem.ValidationError, match=r"particles\[0\].insert: fill_region "
                       r"placed \d+ of 400 requested spheres"):
        build_simulation(parse_case(SHORTFALL_CASE), with_outputs=False)
    text = SHORTFALL_CASE.replace("seed = 3\n", 'seed = 3\non_shortfall = "warn"\n'
                                  "pooled_attempts = true\nmax_attempts = 50\n")
    with pytest.warns(InsertionShortfallWarning) as caught:
        simulation, _ = build_simulation(parse_case(text), with_outputs=False)
    placed = simulation.particles.count
    assert 0 < placed < 400
    assert str(caught[0].message).startswith(
        f"particles[0].insert: {placed} of the 400 requested spheres fit in the region and "
        "are inserted")
    assert simulation.max_overlap_ratio() == 0.0
