"""State dicts (fragdem.state_dict): every stateful object gives its state as plain data and
takes it back exactly, refuses a damaged state naming the entry at fault, and lists every
attribute it has (so that new state is not forgotten). Checkpoint files written before state
dicts existed load and save again to the same file."""
import copy
import json
from pathlib import Path

import h5py
import numpy as np
import pytest

import fragdem
from fragdem.contact.model import ContactModel
from fragdem.fragmentation.stage import FragmentationStage
from fragdem.io.checkpoint import load_checkpoint, save_checkpoint
from fragdem.materials import MaterialTable
from fragdem.mesh import MeshWall, MeshWallSet
from fragdem.motion import ConstantVelocity, Vibration
from fragdem.neighbor import NeighborList
from fragdem.state import PairHistory, ParticleArrays
from fragdem.state_dict import StateError, plain_scalar
from fragdem.walls import PlaneWall, WallSet

# (the breakage case makes fragments whose Rayleigh time is under five time steps: it warns)
pytestmark = pytest.mark.filterwarnings("ignore::fragdem.simulation.TimestepWarning")
DATA = Path(__file__).parent / "data" / "checkpoints"
# the pair parameters of the sub-models added after the stored checkpoint was written
HYSTERESIS_DATASETS = ("interactions/max_elastic_stiffness_ratio",
                       "interactions/adhesion_stiffness_ratio", "interactions/plasticity_depth")
BOX = 0.012


def breakage_case() -> fragdem.Simulation:
    """27 breakable spheres with rolling friction in a box of planes (a vibrating floor) under
    a descending triangulated lid: every kind of state (fragments, events, mesh slots, rolling
    springs, impact history)."""
    sim = fragdem.Simulation(timestep=5e-6, gravity=(0.0, 0.0, -9.81))
    sim.add_material("rock", density=2500.0, youngs_modulus=1e7, poissons_ratio=0.3,
                     breakage_e0_times_d=2e-9, breakage_size_param=40.0,
                     breakage_probability_param=1e7)
    sim.add_material("steel", density=7800.0, youngs_modulus=2e7, poissons_ratio=0.28)
    for a, b in (("rock", "rock"), ("rock", "steel"), ("steel", "steel")):
        sim.set_interaction(a, b, restitution=0.6, friction=0.4, rolling_friction=0.05,
                            rolling_viscous_damping=0.3)
    sim.contact_model = ContactModel(normal="hertz/fragmentation/bruchmueller",
                                     rolling_friction="epsd2", fragmentation_interval=5,
                                     max_fragments=3, seed=3)
    sim.add_wall(PlaneWall((0, 0, 0), (0, 0, 1), "steel", name="floor",
                           motion=Vibration((0, 0, 1e-4), 40.0, phase=0.3)))
    for axis in (0, 1):
        for sign, at in ((1.0, 0.0), (-1.0, BOX)):
            normal, point = np.zeros(3), np.zeros(3)
            normal[axis], point[axis] = sign, at
            sim.add_wall(PlaneWall(tuple(point), tuple(normal), "steel"))
    vertices = np.array([(0, 0, BOX), (BOX, 0, BOX), (BOX, BOX, BOX), (0, BOX, BOX)])
    sim.add_mesh_wall(MeshWall(vertices, np.array([(0, 1, 2), (0, 2, 3)]), "steel", name="lid",
                               motion=ConstantVelocity((0.0, 0.0, -0.2)), max_contacts=3))
    grid = (np.indices((3, 3, 3)).reshape(3, -1).T + 0.5) * 0.004
    rng = np.random.default_rng(4)
    sim.add_particles(grid, 1.5e-3, "rock", velocities=rng.normal(0.0, 1.5, (27, 3)),
                      angular_velocities=rng.normal(0.0, 50.0, (27, 3)))
    sim.operation_state["feed"] = {"inserted": 3, "note": "x"}
    return sim


@pytest.fixture(scope="module")
def running():
    """The breakage case after 203 steps (fragments growing, contacts open), the last 53 with
    a smaller time step (the time then counts from step 150)."""
    sim = breakage_case()
    sim.run(150, progress=False)
    sim.timestep = 4.5e-6
    sim.run(53, progress=False)
    assert sim.state_dict()["time_origin_step"] == 150
    assert sim._fragmentation_stage.events and sim._fragmentation_stage.growing
    assert sim.neighbors.pair_count and np.any(sim.pair_history.contact_history != 0.0)
    assert np.any(sim.particles.wall_overlap[:, sim.mesh_walls.columns(0)] > 0.0)
    return sim


def assert_same(left, right, path="state"):
    """Two state dicts hold the same plain data: equal keys, equal values, arrays with the same
    dtype, shape and bits (NaN equal to NaN)."""
    assert type(left) is type(right) or (plain_scalar(left) and plain_scalar(right)), path
    if isinstance(left, dict):
        assert list(left) == list(right), path
        for key in left:
            assert_same(left[key], right[key], f"{path}[{key!r}]")
    elif isinstance(left, list):
        assert len(left) == len(right), path
        for index, (a, b) in enumerate(zip(left, right)):
            assert_same(a, b, f"{path}[{index}]")
    elif isinstance(left, np.ndarray):
        assert left.dtype == right.dtype and left.shape == right.shape, path
        assert np.array_equal(left, right, equal_nan=left.dtype.kind == "f"), path
    else:
        assert left == right or (left != left and right != right), path


def _plain(value):
    """Whether a state dict holds plain data only."""
    if isinstance(value, dict):
        return all(isinstance(key, str) and _plain(item) for key, item in value.items())
    if isinstance(value, list):
        return all(_plain(item) for item in value)
    return isinstance(value, np.ndarray) or plain_scalar(value)


# -- round trips ----------------------------------------------------------------------------------
def _parts(sim):
    """(name, object, how a new object is made from its state) of every stateful part."""
    stage = sim._fragmentation_stage

    def new_stage(state):
        fresh = FragmentationStage(sim.contact_model)
        fresh.load_state_dict(state)
        return fresh

    def new_walls(state):
        fresh = WallSet()
        fresh.load_state_dict(state)
        return fresh

    def new_meshes(state):
        fresh = MeshWallSet()
        fresh.load_state_dict(state)
        return fresh

    def new_particles(state):
        fresh = ParticleArrays()
        fresh.load_state_dict(state)
        return fresh

    return [
        ("contact_model", sim.contact_model, ContactModel.from_state_dict),
        ("materials", sim.materials, MaterialTable.from_state_dict),
        ("plane wall", sim.walls.walls[0], PlaneWall.from_state_dict),
        ("walls", sim.walls, new_walls),
        ("mesh wall", sim.mesh_walls.meshes[0], MeshWall.from_state_dict),
        ("mesh walls", sim.mesh_walls, new_meshes),
        ("particles", sim.particles, new_particles),
        ("pair history", sim.pair_history, PairHistory.from_state_dict),
        ("neighbors", sim.neighbors, NeighborList.from_state_dict),
        ("fragmentation", stage, new_stage),
        ("simulation", sim, fragdem.Simulation.from_state_dict),
    ]


def test_every_state_dict_is_plain_data_and_round_trips(running):
    for name, part, make in _parts(running):
        assert _plain(part.state_dict()), name
        state = copy.deepcopy(part.state_dict())   # (edited below)
        again = make(state)
        assert type(again) is type(part), name
        assert_same(part.state_dict(), again.state_dict(), name)
        # loading copies: editing the state afterwards does not reach the new object
        arrays = [value for value in state.values()
                  if isinstance(value, np.ndarray) and value.size and value.dtype.kind == "f"]
        before = copy.deepcopy(again.state_dict())
        for value in arrays:
            value[...] = -7.0
        assert_same(before, again.state_dict(), name)


def test_a_simulation_made_from_a_state_dict_shares_nothing_with_it(running):
    state = copy.deepcopy(running.state_dict())
    sim = fragdem.Simulation.from_state_dict(state)
    state["operation_state"]["feed"]["inserted"] = 99
    state["fragmentation"]["events"][0]["step"] = -1
    state["neighbors"]["pair_i"][:] = -1
    assert sim.operation_state == {"feed": {"inserted": 3, "note": "x"}}
    assert sim.breakage_events[0]["step"] > 0
    assert np.all(sim.neighbors.pair_i >= 0)


def test_round_trip_keeps_what_the_kernels_read_bit_for_bit(running):
    sim = running
    wall = PlaneWall((0, 0, 0), (0.3, 0.1, 1.0), "steel")
    again = PlaneWall.from_state_dict(wall.state_dict())
    assert np.array_equal(again.unit_normal, wall.unit_normal)
    assert again == wall
    mesh = sim.mesh_walls.meshes[0]
    again = MeshWall.from_state_dict(mesh.state_dict())
    for name in ("vertices", "triangles", "normals"):
        assert np.array_equal(getattr(again, name), getattr(mesh, name)), name
    assert again.motion.to_spec() == mesh.motion.to_spec()
    assert ContactModel.from_state_dict(sim.contact_model.state_dict()) == sim.contact_model
    table = MaterialTable.from_state_dict(sim.materials.state_dict())
    assert table.materials == sim.materials.materials
    assert table.interactions == sim.materials.interactions


def test_a_simulation_from_its_state_dict_continues_bit_identically():
    reference = breakage_case()
    sim = breakage_case()
    reference.run(260, progress=False)
    sim.run(203, progress=False)
    resumed = fragdem.Simulation.from_state_dict(sim.state_dict())
    resumed.run(57, progress=False)
    assert_same(*(_comparable(state) for state in (reference, resumed)))


def _comparable(sim):
    """Its state dict less what a run split in two counts otherwise: the wall time, the
    particles checked at a run's start (the second start counts those after the breakage)
    and the builds of the mesh candidate lists (rebuilt after a load, same lists)."""
    state = sim.state_dict() | {"wall_time": 0.0, "checked_count": 0}
    state["mesh_walls"] = state["mesh_walls"] | {"candidate_builds": 0}
    return state


# -- damaged states -------------------------------------------------------------------------------
def _damaged(state, path, edit):
    """A deep copy of ``state`` with the entry at ``path`` edited (None: removed; an entry
    that is not there gets edit(None))."""
    state = copy.deepcopy(state)
    node = state
    for key in path[:-1]:
        node = node[key]
    if edit is None:
        del node[path[-1]]
    else:
        node[path[-1]] = edit(node.get(path[-1]) if isinstance(node, dict) else node[path[-1]])
    return state


@pytest.mark.parametrize("part, path, edit, fragment", [
    ("particles", ("positions",), None, "state['positions'] is missing"),
    ("particles", ("positions",), lambda a: a[:-1], "state['positions'] has shape"),
    ("particles", ("radii",), lambda a: a.astype(np.float32),
     "state['radii'] has dtype float32, expected float64"),
    ("particles", ("W",), lambda v: 2.5, "state['W'] = 2.5 must be an integer"),
    ("particles", ("I",), lambda v: 1, "I = 1"),
    ("particles", ("colour",), lambda v: np.zeros(3), "unknown particle fields ['colour']"),
    ("pair history", ("overlap",), lambda a: a[:-1], "pair history arrays have lengths"),
    ("pair history", ("contact_history",), lambda a: np.zeros((a.shape[0], 5)),
     "state['contact_history'] has 5 columns"),
    ("neighbors", ("pair_j",), lambda a: a + 10 ** 6, "state['pair_j'] has entries outside"),
    ("neighbors", ("owned_start",), lambda a: a[::-1].copy(),
     "state['owned_start'] is not a valid offset array"),
    ("neighbors", ("reference_ids",), lambda a: a[::-1].copy(),
     "state['reference_ids'] are not the ids"),
    ("neighbors", ("multilevel",), lambda v: "sometimes",
     "state['multilevel'] = 'sometimes' is not one of"),
    ("mesh wall", ("normals",), lambda a: -a,
     "state['normals'] is not the normals of state['triangles']"),
    ("mesh wall", ("scale",), lambda v: -1.0, "state['scale'] = -1.0 must be > 0"),
    ("mesh wall", ("motion",), lambda v: {"type": "spin"}, "state['motion'].type = 'spin'"),
    ("plane wall", ("unit_normal",), lambda a: -a, "state['unit_normal'] = "),
    ("walls", ("name",), lambda v: v[:-1], "state['name'] must be a list of 5 strings"),
    ("walls", ("motion",), lambda v: [{}] + v[1:], "state['motion'][0].type is required"),
    ("mesh walls", ("meshes", 0, "triangles"), None,
     "state['meshes'][0]['triangles'] is missing"),
    ("materials", ("materials", 1, "colour"), lambda v: 1,
     "state['materials'][1] has unknown material properties ['colour']"),
    ("materials", ("interactions", "friction"), lambda a: a[:1],
     "state['interactions']['friction'] has shape (1,), expected (3,)"),
    ("contact_model", ("speed",), lambda v: 3, "state has unknown settings ['speed']"),
    ("fragmentation", ("unwritten_events",), lambda v: 10 ** 6, "unwritten_events = 1000000"),
    ("fragmentation", ("extra",), lambda v: {"colour": 1}, "stage attribute 'colour'"),
    ("simulation", ("particles", "W"), lambda v: 3,
     "particle arrays for W = 3 wall columns, but the stored walls need 5 plane walls + 3"),
    ("simulation", ("mesh_walls", "plane_count"), lambda v: 9,
     "state['mesh_walls']['plane_count'] = 9 must lie in [0, 5]"),
    ("simulation", ("pair_history", "shear"), lambda a: a[:-1],
     "state['pair_history']['shear'] has shape"),
    ("simulation", ("next_id",), lambda v: 1, "next_id = 1 is not above"),
    ("simulation", ("neighbors", "skin"), None, "state['neighbors']['skin'] is missing"),
    ("simulation", ("domain_lower",), lambda v: np.zeros(3), "only one of state['domain_lower']"),
])
def test_a_damaged_state_is_refused_naming_the_entry(running, part, path, edit, fragment):
    parts = {name: (obj, make) for name, obj, make in _parts(running)}
    obj, make = parts[part]
    damaged = _damaged(obj.state_dict(), path, edit)
    with pytest.raises(StateError) as caught:
        make(damaged)
    assert fragment in str(caught.value), str(caught.value)


def test_a_settings_error_is_a_validation_error_not_a_state_error(running):
    state = running.materials.state_dict()
    state["materials"][0]["density"] = -1.0
    with pytest.raises(fragdem.errors.ValidationError) as caught:
        MaterialTable.from_state_dict(state)
    assert not isinstance(caught.value, StateError)
    assert "density" in str(caught.value)


# -- every attribute is listed --------------------------------------------------------------------
def test_every_attribute_of_every_stateful_object_is_listed(running):
    """New state must go into the state dict (or be listed as not state, with the reason)."""
    sim = running
    objects = [sim, sim.walls, sim.walls.walls[0], sim.mesh_walls,
               sim.mesh_walls.meshes[0], sim.particles, sim.pair_history, sim.neighbors,
               fragdem.Simulation(timestep=1e-6), WallSet(), MeshWallSet(), ParticleArrays(),
               PairHistory(), NeighborList(1.0)]
    for obj in objects:
        known, other = type(obj).STATE_ATTRIBUTES, type(obj).NOT_IN_STATE
        assert set(vars(obj)) - (known | other) == set(), type(obj).__name__
        assert not known & other, type(obj).__name__
    stage = sim._fragmentation_stage
    other = {name for name, value in vars(stage).items()
             if name not in stage.STATE_ATTRIBUTES | stage.NOT_IN_STATE}
    assert other and all(plain_scalar(getattr(stage, name)) for name in other)
    assert set(stage.state_dict()["extra"]) == other


# -- files written before state dicts -------------------------------------------------------------
def _file_content(path):
    """Every attribute and dataset of an HDF5 file by path (values, dtypes, checksums)."""
    content = {}

    def visit(name, node):
        for key, value in node.attrs.items():
            content[f"{name}@{key}"] = (type(value), np.asarray(value).tolist())
        if isinstance(node, h5py.Dataset):
            data = node.asstr()[()].tolist() if h5py.check_string_dtype(node.dtype) \
                else node[()]
            content[name] = (str(node.dtype), node.shape, node.fletcher32,
                             json.dumps(np.asarray(data).tolist()))

    with h5py.File(path, "r") as file:
        visit("/", file)
        file.visititems(visit)
    return content


def test_a_checkpoint_written_before_state_dicts_loads_and_saves_the_same_file(tmp_path):
    """tests/data/checkpoints/format2_breakage_mesh.h5: format 2 as written by fragdem before
    state dicts (make_format2.py, the case above with max_fragments 3, 303 steps). It loads,
    and saving it again gives the same file with only what came after it added (the attribute
    /pair_history track_impacts, the rolling torques on mesh walls /particles/wall_torque,
    each material's breakage_energy_basis, the release times of stream feeds
    /particles/release_time, the pair parameters of model hooke/hysteresis, the root's
    initial_overlap_tolerance, the particles' clump index /particles/clump, the load copy of
    the wall contact history /particles/wall_load_history) and the rolling spring under the
    names of the generic contact history, so nothing was lost or changed on the way."""
    original = DATA / "format2_breakage_mesh.h5"
    sim = load_checkpoint(original)
    assert sim.step == 303 and sim.mesh_walls.meshes[0].name == "lid"
    path = save_checkpoint(sim, tmp_path / "again.h5")
    renamed = {"particles@R": "particles@H",
               "particles/wall_rolling_history": "particles/wall_contact_history",
               "pair_history/rolling_history": "pair_history/contact_history"}
    before = {renamed.get(key, key): value for key, value in _file_content(original).items()}
    after = _file_content(path)
    assert set(after) - set(before) == {"pair_history@track_impacts", "particles/wall_torque",
                                        "particles/release_time", "particles/clump",
                                        "particles/wall_load_history",
                                        "materials/0@breakage_energy_basis",
                                        "materials/1@breakage_energy_basis",
                                        "/@initial_overlap_tolerance",
                                        *HYSTERESIS_DATASETS}
    assert set(before) - set(after) == set()
    for key in before:
        assert before[key] == after[key], key
    loaded = load_checkpoint(path)
    sim.run(20, progress=False)
    loaded.run(20, progress=False)
    assert_same(_comparable(sim), _comparable(loaded))


def test_a_checkpoint_written_before_rolling_friction_and_cohesion_loads(tmp_path):
    """Files of format 2 written before the rolling-friction and cohesion sub-models have no
    rolling springs (/particles R, wall_rolling_history, /pair_history/rolling_history), no
    pair parameters of those models and no such contact-model settings."""
    path = tmp_path / "before.h5"
    path.write_bytes((DATA / "format2_breakage_mesh.h5").read_bytes())
    with h5py.File(path, "a") as file:
        for name in ("rolling_friction", "cohesion"):
            del file["contact_model"].attrs[name]
        for name in ("rolling_friction", "rolling_viscous_damping", "cohesion_energy_density"):
            del file["interactions"][name]
        del file["particles"].attrs["R"]
        del file["particles/wall_rolling_history"]
        del file["pair_history/rolling_history"]
    original = load_checkpoint(DATA / "format2_breakage_mesh.h5")
    sim = load_checkpoint(path)
    assert sim.contact_model.rolling_friction == "off"
    assert sim.particles.wall_contact_history.shape == (67, 8, 0)
    assert sim.pair_history.contact_history.shape == (sim.neighbors.pair_count, 0)
    for name in ("positions", "velocities", "wall_shear", "damage"):
        assert np.array_equal(sim.particles.field(name), original.particles.field(name)), name
    assert_same(sim.pair_history.state_dict() | {"contact_history": 0},
                original.pair_history.state_dict() | {"contact_history": 0})
    sim.run(5, progress=False)
    assert np.all(np.isfinite(sim.particles.positions))
