"""fragdem convert: atoms that a deck makes itself (lattice, create_atoms, set, group, region
mesh/tet) and the atoms that no fix nve/sphere integrates.

The counts are LIGGGHTS 3.8's, measured with the same commands (``create_atoms`` followed by
``write_dump``); the tetrahedral mesh is the unit cube cut into the six tetrahedra of its
Kuhn triangulation, whose inner faces (x = y, y = z, x = z) pass through lattice points:
LIGGGHTS counts a point on a face as outside every tetrahedron of that face.
"""
from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest

from fragdem import build_simulation
from fragdem.convert import DeckError, convert_deck, read_deck
from fragdem.io.case import load_case

HEADER = """\
units       si
atom_style  granular
boundary    f f f
region      box block {box} units box
create_box  1 box
fix m1 all property/global youngsModulus peratomtype 5e6
fix m2 all property/global poissonsRatio peratomtype 0.45
fix m3 all property/global coefficientRestitution peratomtypepair 1 0.9
fix m4 all property/global coefficientFriction peratomtypepair 1 0.05
pair_style  gran model hertz tangential history
pair_coeff  * *
timestep    1e-5
"""


def kuhn_cube(path):
    """The unit cube as six tetrahedra (one per order of the axes from (0,0,0) to (1,1,1)),
    written as a legacy VTK unstructured grid."""
    points = [(i & 1, (i >> 1) & 1, (i >> 2) & 1) for i in range(8)]
    tetrahedra = []
    for order in itertools.permutations(range(3)):
        corner, chain = [0, 0, 0], [0]
        for axis in order:
            corner[axis] = 1
            chain.append(corner[0] + 2 * corner[1] + 4 * corner[2])
        tetrahedra.append(chain)
    lines = ["# vtk DataFile Version 2.0", "unit cube", "ASCII", "DATASET UNSTRUCTURED_GRID",
             f"POINTS {len(points)} double", *(" ".join(map(str, p)) for p in points),
             "CELLS 6 30", *("4 " + " ".join(map(str, t)) for t in tetrahedra),
             "CELL_TYPES 6", *["10"] * 6]
    path.write_text("\n".join(lines) + "\n")


def created(tmp_path, box, commands) -> int:
    deck = tmp_path / "in.deck"
    deck.write_text(HEADER.format(box=box) + commands + "\nrun 1\n")
    return sum(len(table["rows"]) for table in read_deck(deck).particle_tables)


@pytest.mark.parametrize("box, commands, liggghts", [
    # [lower, upper) along each axis, whatever the boundary: 4 of the 5 points per axis
    ("-1 1 -1 1 -1 1", "lattice sc 0.5\ncreate_atoms 1 box", 64),
    # a cylinder region keeps its surface; fcc's four basis points
    ("-1 1 -1 1 -1 1", "region c cylinder z 0 0 0.5 -0.5 0.5 units box\n"
     "lattice fcc 0.25\ncreate_atoms 1 region c", 221),
    # a block region keeps its faces: 5^3 corners + 4^3 body centres
    ("-1 1 -1 1 -1 1", "region c block -0.5 0.5 -0.5 0.5 -0.5 0.5 units box\n"
     "lattice bcc 0.25\ncreate_atoms 1 region c", 189),
    # 9 x 8 x 7: the points with three different coordinates (the others are on inner faces)
    ("-10 10 -10 10 -10 10", "region m mesh/tet file cube.vtk scale 1. move 0. 0. 0. rotate "
     "0. 0. 0. units box\nlattice sc 0.1\ncreate_atoms 1 region m", 504),
    # moved by half a spacing: 10 x 9 x 8 (inner faces still through lattice points)
    ("-10 10 -10 10 -10 10", "region m mesh/tet file cube.vtk scale 1. move 0.05 0.05 0.05 "
     "rotate 0. 0. 0. units box\nlattice sc 0.1\ncreate_atoms 1 region m", 720),
    # moved, then rotated about x, y and z in this order
    ("-10 10 -10 10 -10 10", "region m mesh/tet file cube.vtk scale 1. move 0.05 0.05 0.05 "
     "rotate 10. 20. 30. units box\nlattice sc 0.1\ncreate_atoms 1 region m", 998),
])
def test_create_atoms_places_what_liggghts_places(tmp_path, box, commands, liggghts):
    kuhn_cube(tmp_path / "cube.vtk")
    assert created(tmp_path, box, commands) == liggghts


def test_the_mesh_is_moved_then_scaled(tmp_path):
    """scale 2 move 0.5 0 0: the cube ends at x = 1 .. 3 (moved first); scaled first it would
    be at 0.5 .. 2.5."""
    kuhn_cube(tmp_path / "cube.vtk")
    deck = tmp_path / "in.deck"
    deck.write_text(HEADER.format(box="-10 10 -10 10 -10 10")
                    + "region m mesh/tet file cube.vtk scale 2. move 0.5 0. 0. rotate 0. 0. 0."
                    + " units box\nrun 1\n")
    vertices = read_deck(deck).regions["m"]["vertices"]
    assert vertices[:, 0].min() == 1.0 and vertices[:, 0].max() == 3.0


DROP = HEADER.format(box="-0.1 0.1 -0.1 0.1 0 0.2") + """\
fix gravi all gravity 9.81 vector 0.0 0.0 -1.0
region cube block -0.02 0.02 -0.02 0.02 0.05 0.09 units box
{before}
lattice sc 0.02
create_atoms 1 region cube
set group all density 2500 diameter 0.01
{after}
run 100
"""


def test_atoms_no_fix_integrates_are_held_where_they_are(tmp_path):
    """As LIGGGHTS' mesh_tet tutorial: the group of fix nve/sphere is made before the atoms, so
    it is empty, and LIGGGHTS moves none of them (gravity or not)."""
    deck = tmp_path / "in.deck"
    deck.write_text(DROP.format(before="group nve_group region box",
                                after="fix integr nve_group nve/sphere"))
    result = convert_deck(deck, tmp_path / "case")
    assert result.case["particles"] == [{"file": "create_atoms_1_held.csv", "held": True}]
    assert result.case["materials"][0]["density"] == 2500.0
    simulation, steps = build_simulation(load_case(result.case_path), tmp_path / "out")
    assert simulation.particles.count == 18 and steps == 100   # 3 x 3 x 2
    assert np.all(simulation.particles.radii == 0.005)
    start = simulation.particles.positions.copy()
    simulation.run(steps, progress=False)
    assert np.array_equal(simulation.particles.positions, start)


def test_atoms_in_the_integrated_group_fall(tmp_path):
    """The same atoms with the group made after them: they fall freely for 1 ms."""
    deck = tmp_path / "in.deck"
    deck.write_text(DROP.format(before="", after="group nve_group region box\n"
                                "fix integr nve_group nve/sphere"))
    result = convert_deck(deck, tmp_path / "case")
    assert result.case["particles"] == [{"file": "create_atoms_1.csv"}]
    simulation, steps = build_simulation(load_case(result.case_path), tmp_path / "out")
    start = simulation.particles.positions.copy()
    simulation.run(steps, progress=False)
    drop = start[:, 2] - simulation.particles.positions[:, 2]
    # velocity Verlet under constant gravity is exact: 1/2 g t^2 at every step
    np.testing.assert_allclose(drop, 0.5 * 9.81 * (100e-5) ** 2, rtol=1e-9)


def test_a_group_by_region_holds_part_of_the_atoms(tmp_path):
    """group NAME region R after the atoms: only those inside are integrated; the held ones
    are listed with the difference (the moving atoms pass through them in fragdem)."""
    deck = tmp_path / "in.deck"
    deck.write_text(DROP.format(before="", after="region low block -0.1 0.1 -0.1 0.1 0 0.06 "
                                "units box\ngroup nve_group region low\n"
                                "fix integr nve_group nve/sphere"))
    result = convert_deck(deck, tmp_path / "case")
    assert result.case["particles"] == [{"file": "create_atoms_1.csv"},
                                        {"file": "create_atoms_1_held.csv", "held": True}]
    rows = (tmp_path / "case" / "create_atoms_1.csv").read_text().splitlines()[1:]
    assert len(rows) == 9 and all(float(row.split(",")[2]) == pytest.approx(0.06)
                                  for row in rows)
    note = next(note for note in result.notes if "held" in note.effect)
    assert note.kind == "approximated" and "9 atoms" in note.effect


def test_created_atoms_keep_liggghts_defaults_without_set(tmp_path):
    """Diameter 1 m and density 1 kg/m^3 (LAMMPS atom_style sphere) until set changes them."""
    deck = tmp_path / "in.deck"
    deck.write_text(HEADER.format(box="-2 2 -2 2 -2 2")
                    + "lattice sc 2\ncreate_atoms 1 single 0 0 0\nset type 1 density 3\nrun 1\n")
    (table,) = read_deck(deck).particle_tables
    assert table["rows"] == [{"type": 1, "diameter": 1.0, "density": 3.0, "x": 0.0, "y": 0.0,
                              "z": 0.0, "vx": 0.0, "vy": 0.0, "vz": 0.0, "wx": 0.0, "wy": 0.0,
                              "wz": 0.0}]


@pytest.mark.parametrize("commands, message", [
    ("create_atoms 1 box", "create_atoms needs a lattice command before it"),
    ("region m mesh/tet file cube.vtk move 0 0 0 scale 1 rotate 0 0 0\nrun 1",
     "needs 'file F scale s move dx dy dz rotate ax ay az' in this order"),
    ("region m mesh/tet file none.vtk scale 1 move 0 0 0 rotate 0 0 0",
     "tetrahedral mesh .*none.vtk.* cannot be read"),
    ("lattice sc 0", "lattice scale = '0' must be > 0"),
    ("lattice sc 1\ncreate_atoms 1 box\nset group all diameter -1", "set diameter = -1.0 must"),
    ("set group ghosts density 3", "group 'ghosts' is not defined"),
])
def test_bad_atom_commands_say_what_is_wrong(tmp_path, commands, message):
    kuhn_cube(tmp_path / "cube.vtk")
    deck = tmp_path / "in.deck"
    deck.write_text(HEADER.format(box="-2 2 -2 2 -2 2") + commands + "\nrun 1\n")
    with pytest.raises(DeckError, match=message):
        read_deck(deck)


def test_untranslated_lattice_options_are_listed(tmp_path):
    deck = tmp_path / "in.deck"
    deck.write_text(HEADER.format(box="-2 2 -2 2 -2 2")
                    + "lattice hcp 1\ncreate_atoms 1 box\nrun 1\n")
    conversion = read_deck(deck)
    assert not conversion.particle_tables
    assert [note.kind for note in conversion.notes if "lattice" in note.effect] == \
        ["untranslated", "untranslated"]


def test_set_density_after_read_data_gives_the_material_that_density(tmp_path):
    """The densities of a type are those of its atoms after the deck's set commands: a data
    file's 2500 kg/m^3 replaced by set is not a second density of the type."""
    deck = tmp_path / "in.deck"
    source = (Path(__file__).resolve().parents[1] / "data" / "decks")
    (tmp_path / "particles.data").write_bytes((source / "particles.data").read_bytes())
    deck.write_text((source / "read_data.deck").read_text().replace(
        "timestep", "set type 1 density 2800\ntimestep"))
    result = convert_deck(deck)
    assert [m["density"] for m in result.case["materials"]] == [2800.0, 3000.0]
    assert not any("densit" in note.effect for note in result.notes)
