"""fragdem convert: LIGGGHTS decks written for these tests, converted and compared with case
files written by hand (tests/data/decks)."""
from __future__ import annotations

import shutil
import tomllib
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import fragdem
from fragdem.cli import main
from fragdem.convert import DeckError, convert_deck
from fragdem.io.case import load_case, parse_case

DECKS = Path(__file__).resolve().parents[1] / "data" / "decks"


def model_of(case):
    return case.model.model_dump(exclude={"conversion"})


def assert_same(converted, by_hand, path="case"):
    """Equal mappings, numbers to rounding (a cylinder's height is hi - lo of the deck)."""
    if isinstance(by_hand, dict):
        assert isinstance(converted, dict) and converted.keys() == by_hand.keys(), path
        for key in by_hand:
            assert_same(converted[key], by_hand[key], f"{path}.{key}")
    elif isinstance(by_hand, (list, tuple)):
        assert isinstance(converted, (list, tuple)) and len(converted) == len(by_hand), path
        for index, (mine, theirs) in enumerate(zip(converted, by_hand)):
            assert_same(mine, theirs, f"{path}[{index}]")
    elif isinstance(by_hand, float) and not isinstance(converted, bool):
        assert converted == pytest.approx(by_hand, rel=1e-12, abs=1e-300), path
    else:
        assert converted == by_hand, path


def notes_by_line(result):
    return {note.line: note for note in result.notes}


def test_every_command_equals_the_hand_written_case(tmp_path):
    result = convert_deck(DECKS / "every_command.deck", tmp_path)
    converted = load_case(result.case_path)
    by_hand = load_case(DECKS / "every_command.toml")
    assert_same(model_of(converted), model_of(by_hand))
    # the meshes (a wall and the stream's face) are copied beside the case, with relative paths
    assert converted.model.meshes[0].file == "meshes/plate.stl"
    assert converted.model.feeds[1].face.file == "meshes/face.stl"
    for name in ("plate.stl", "face.stl"):
        assert (tmp_path / "meshes" / name).read_bytes() == \
            (DECKS / "meshes" / name).read_bytes()
    # what it could not express exactly is said, with the deck's line numbers
    notes = notes_by_line(result)
    assert notes[10].kind == "approximated" and "first" in notes[10].effect   # index 400 800
    assert 38 not in notes and 40 not in notes     # a cylinder, a sliding ycylinder: exact
    assert notes[39].kind == "approximated" and "rad/s" in notes[39].effect   # turning drum
    assert notes[57].kind == "approximated" and "held" in notes[57].effect    # the stream
    assert not any("has no" in note.effect for note in result.notes)


def test_the_converted_case_records_its_notes(tmp_path):
    result = convert_deck(DECKS / "every_command.deck", tmp_path)
    case = load_case(result.case_path)
    assert case.model.conversion.source == "every_command.deck"
    recorded = [(note.line, note.kind) for note in case.model.conversion.notes]
    assert recorded == [(note.line, note.kind) for note in result.notes]
    text = result.case_path.read_text()
    assert "# line 39 (approximated): fix drum all wall/gran" in text


def test_cylinder_walls_and_stream_feeds_in_the_toml_text(tmp_path):
    """The case file's text (not only what the reader makes of it) holds the cylinder and the
    stream feed with the keys of the case-file schema."""
    result = convert_deck(DECKS / "every_command.deck", tmp_path)
    document = tomllib.loads(result.case_path.read_text())
    assert document["walls"][2] == {"type": "cylinder", "material": "type2", "axis": "z",
                                    "radius": 0.05, "point": [0.05, 0.05, 0.0], "name": "tube"}
    stream = document["feeds"][1]
    assert stream["mode"] == "stream" and stream["face"] == {"file": "meshes/face.stl"}
    assert stream["extrude_length"] == 0.01 and stream["velocity"] == [0.0, 0.0, -1.0]
    assert stream["mass_rate"] == 0.02 and stream["max_count"] == 300
    assert "region" not in stream and "every" not in stream and "end_time" not in stream
    assert document["feeds"][0]["max_mass"] == 0.05


STREAM = ("fix face all mesh/surface file {face} type 1{transforms}\n"
          "fix ins all insert/stream seed 7 distributiontemplate pdd nparticles {count} "
          "massrate 0.5 overlapcheck yes vel constant 0 0 -2.0 insertion_face face {depth}\n")


def stream_deck(tmp_path, transforms="", depth="extrude_length 0.004", count="6", extra=""):
    """drop.deck with its insert/pack replaced by a stream through a face at z = 0.08."""
    text = (DECKS / "drop.deck").read_text()
    pack = text[text.index("fix ins"):text.index("thermo")]
    face = (DECKS / "meshes" / "face.stl").as_posix()
    text = text.replace(pack, STREAM.format(face=face, transforms=transforms, depth=depth,
                                            count=count) + extra)
    text = text.replace("block -0.02 0.02 -0.02 0.02 0 0.08", "block 0 0.1 0 0.1 0 0.2")
    deck = tmp_path / "stream.deck"
    deck.write_text(text)
    return deck


def test_a_stream_face_with_transforms_is_written_out(tmp_path):
    """A face that is moved or rotated (not only scaled) is written as its vertices: the
    square 0.02..0.08 at z = 0.08, scaled by 0.5 and moved up by 0.01."""
    feed = convert_deck(stream_deck(tmp_path, " scale 0.5 move 0 0 0.01", "insert_every 200")
                        ).case["feeds"][0]
    assert feed["every"] == 200 and "extrude_length" not in feed
    vertices = np.array(feed["face"]["vertices"])
    expected = {(0.01, 0.01, 0.05), (0.04, 0.01, 0.05), (0.04, 0.04, 0.05), (0.01, 0.04, 0.05)}
    assert {tuple(np.round(vertex, 12)) for vertex in vertices} == expected
    assert len(feed["face"]["triangles"]) == 2
    # a scale alone keeps the file
    feed = convert_deck(stream_deck(tmp_path, " scale 0.5")).case["feeds"][0]
    assert feed["face"] == {"file": "meshes/face.stl", "scale": 0.5}


@pytest.mark.parametrize("depth, message", [
    ("", "needs exactly one of extrude_length and insert_every .* gives neither"),
    ("extrude_length 0.004 insert_every 200",
     "needs exactly one of extrude_length and insert_every .* gives extrude_length and "
     "insert_every"),
])
def test_a_stream_needs_one_packet_depth(tmp_path, depth, message):
    with pytest.raises(DeckError, match=message):
        convert_deck(stream_deck(tmp_path, depth=depth))


def test_a_stream_needs_a_velocity(tmp_path):
    deck = stream_deck(tmp_path)
    deck.write_text(deck.read_text().replace("vel constant 0 0 -2.0 ", ""))
    with pytest.raises(DeckError, match="stream.deck:.*insert/stream needs 'vel constant"):
        convert_deck(deck)


def test_a_converted_stream_holds_its_particles_until_the_face(tmp_path):
    """The stream runs: its particles move at exactly the stream velocity (no gravity) until
    they cross the face at z = 0.08, and the cap of 6 particles holds (0.5 kg/s brings 12
    spheres of 4 mm in the first packet of 4 mm / 2 m/s = 200 steps)."""
    from fragdem import build_simulation
    result = convert_deck(stream_deck(tmp_path), tmp_path / "case")
    simulation, steps = build_simulation(load_case(result.case_path), tmp_path / "out")
    simulation.run(100, progress=False)     # 1 ms at 2 m/s: 2 mm, none across yet
    particles = simulation.particles
    assert particles.count == 6
    np.testing.assert_allclose(particles.velocities, [[0.0, 0.0, -2.0]] * 6, rtol=0, atol=1e-15)
    # centres between r and L + r behind the face (LIGGGHTS 3.8's extruded volume), 2 mm on
    heights = particles.positions[:, 2]
    assert np.all(heights >= 0.08 + 0.002 - 0.002 - 1e-12)
    assert np.all(heights <= 0.08 + 0.002 + 0.004 - 0.002 + 1e-12)
    simulation.run(1900, progress=False)
    assert particles.count == 6          # nparticles 6: no more
    assert np.all(simulation.particles.positions[:, 2] < 0.08)
    assert np.all(simulation.particles.velocities[:, 2] < -2.0)   # falling freely since


def test_cylinder_shear_across_a_ycylinder_is_listed(tmp_path):
    deck = tmp_path / "drum.deck"
    text = (DECKS / "drop.deck").read_text()
    deck.write_text(text.replace("thermo", "fix drum all wall/gran model hertz tangential "
                                 "history primitive type 1 ycylinder 0.05 0.0 0.0 shear x 3.0"
                                 "\nthermo"))
    result = convert_deck(deck)
    wall = result.case["walls"][1]
    assert wall["point"] == [0.0, 0.0, 0.0] and "angular_velocity" not in wall
    [note] = [note for note in result.notes if note.command.startswith("fix drum")]
    assert note.kind == "untranslated" and "ycylinder" in note.effect


def test_variables_are_evaluated(tmp_path):
    result = convert_deck(DECKS / "every_command.deck")
    case = result.case
    assert case["domain"]["upper"] == [0.1, 0.1, 0.2]       # ${side}, $(2*v_side)
    assert case["walls"][0]["name"] == "floor"
    assert case["feeds"][0]["region"]["base_center"] == [0.05, 0.05, 0.12]   # ${half}
    assert case["simulation"]["timestep"] == 1e-5           # timestep ${dtime}
    assert case["simulation"]["steps"] == 400 + 600 + 400   # run ${runs}, run 1000 upto


def test_unsupported_commands_are_listed_and_the_rest_converted(tmp_path):
    result = convert_deck(DECKS / "unsupported.deck", tmp_path)
    listed = {(note.line, note.kind) for note in result.notes if note.kind != "ignored"}
    assert listed == {(0, "approximated"),      # no fix nve/sphere: LIGGGHTS moves nothing
                      (11, "untranslated"),     # thermalConductivity
                      (12, "untranslated"),     # rolling_friction epsd3
                      (19, "untranslated"),     # variable atom
                      (20, "untranslated"),     # fix adapt
                      (21, "untranslated"),     # velocity
                      (24, "untranslated"),     # a second time step
                      (27, "untranslated")}     # jump
    case = load_case(result.case_path)
    assert case.model.contact_model.rolling_friction == "off"
    assert case.model.simulation.timestep == 1e-5 and case.steps == 200
    assert case.model.particles[0].insert.count == 20
    output = CliRunner().invoke(main, ["validate", str(result.case_path)])
    assert output.exit_code == 0, output.output


def test_the_cli_converts_and_run_says_what_was_not_translated(tmp_path):
    runner = CliRunner()
    converted = runner.invoke(main, ["convert", str(DECKS / "unsupported.deck"), "-o",
                                     str(tmp_path / "case")])
    assert converted.exit_code == 0, converted.output
    assert "7 commands not translated" in converted.output
    assert "line 20 (untranslated): fix grow all adapt 10 atom diameter v_grow" in \
        converted.output
    ran = runner.invoke(main, ["run", str(tmp_path / "case" / "case.toml"), "-o",
                               str(tmp_path / "out"), "--steps", "5"])
    assert ran.exit_code == 0, ran.output
    assert "converted from the LIGGGHTS deck unsupported.deck: 7 commands not translated" in \
        ran.output
    assert "line 21 (untranslated): velocity all set 0 0 -1" in ran.output


def test_a_converted_deck_runs(tmp_path):
    """drop.deck converted, built and run for its 200 steps: the spheres fall under gravity."""
    from fragdem import build_simulation
    result = convert_deck(DECKS / "drop.deck", tmp_path)
    simulation, steps = build_simulation(load_case(result.case_path), tmp_path / "out")
    assert simulation.particles.count == 20 and steps == 200
    heights = simulation.particles.positions[:, 2].copy()
    simulation.run(steps, progress=False)
    # free fall for 2 ms (most spheres touch nothing yet): at most 1/2 g t^2 lower
    drop = heights - simulation.particles.positions[:, 2]
    assert np.max(drop) == pytest.approx(0.5 * 9.81 * (200e-5) ** 2, rel=1e-3)
    assert (tmp_path / "out" / "thermo.csv").read_text().count("\n") == 1 + 5


def test_read_data_becomes_a_particle_table(tmp_path):
    result = convert_deck(DECKS / "read_data.deck", tmp_path)
    case = load_case(result.case_path)
    assert case.model.particles[0].file == "particles.csv"
    assert [m.density for m in case.model.materials] == [2500.0, 3000.0]
    assert case.model.domain.lower == [-0.05, -0.05, 0.0]
    table = (tmp_path / "particles.csv").read_text().splitlines()
    assert table[0] == "x,y,z,diameter,vx,vy,vz,wx,wy,wz,material"
    assert table[2] == "0.01,0.0,0.01,0.004,0.5,0.0,0.0,0.0,10.0,0.0,type1"
    assert table[3].endswith(",type2")


@pytest.mark.parametrize("replace, message", [
    (("units       si", "units       lj"), "fragdem works in SI units"),
    (("timestep    1e-5", ""), "it has no timestep command"),
    (("run         200", ""), "it has no run command with steps"),
    (("model hertz tangential history\n", "model jkr tangential history\n"),
     "fragdem has the normal models"),
    (("particles_in_region 20", "particles_in_region 20 region nowhere"),
     "region 'nowhere' is not defined"),
    (("fix m1 all property/global youngsModulus peratomtype 1e7\n", ""),
     "youngsModulus is required"),
    # the syntax of LAMMPS and LIGGGHTS 1.x (contactModels/in.oldModels of the tutorials),
    # which LIGGGHTS 3.8 refuses with these errors (measured)
    (("pair_style  gran model hertz tangential history",
      "pair_style  gran/hertz/history 266000.0 NULL 500.0 NULL 0.5 1"),
     "pair_style gran/hertz/history is the syntax of LAMMPS and LIGGGHTS 1.x, not LIGGGHTS "
     "3.x: LIGGGHTS 3.8 refuses it as well \\('Invalid pair style'\\)"),
    (("model hertz tangential history primitive type 1 zplane 0.0",
      "266000.0 NULL 500.0 NULL 0.5 1 zplane 0.0 0.15"),
     "fix wall/gran with positional coefficients is the syntax of LAMMPS"),
    (("fix ins all insert/pack seed 7 distributiontemplate pdd insert_every once overlapcheck "
      "yes &\n    all_in yes region box particles_in_region 20",
      "fix ins all pour 20 1 1 vol 0.3 100 diam 0.004 0.004 dens 2500 2500 region box"),
     "fix pour is the syntax of LAMMPS and LIGGGHTS 1.x, not LIGGGHTS 3.x"),
])
def test_decks_that_cannot_be_converted_say_why(tmp_path, replace, message):
    deck = tmp_path / "bad.deck"
    deck.write_text((DECKS / "drop.deck").read_text().replace(*replace, 1))
    with pytest.raises(DeckError, match=message):
        convert_deck(deck)


def test_multi_type_distributions_split_into_groups(tmp_path):
    deck = tmp_path / "two.deck"
    text = (DECKS / "drop.deck").read_text()
    text = text.replace("create_box  1 box", "create_box  2 box")
    for name, values in (("youngsModulus", "1e7 1e7"), ("poissonsRatio", "0.3 0.3")):
        text = text.replace(f"{name} peratomtype 1e7" if name == "youngsModulus"
                            else f"{name} peratomtype 0.3", f"{name} peratomtype {values}")
    text = text.replace("peratomtypepair 1 0.5", "peratomtypepair 2 0.5 0.5 0.5 0.5")
    text = text.replace("fix pdd all particledistribution/discrete 15485867 1 pts 1.0",
                        "fix pts2 all particletemplate/sphere 15485867 atom_type 2 density "
                        "constant 5000 radius constant 0.002\n"
                        "fix pdd all particledistribution/discrete 15485867 2 pts 0.5 pts2 0.5")
    deck.write_text(text)
    groups = convert_deck(deck).case["particles"]
    # equal masses of two densities: twice the number of the lighter spheres
    assert [group["insert"]["count"] for group in groups] == [13, 7]
    assert [group["material"] for group in groups] == ["type1", "type2"]


def test_did_you_mean_only_for_close_names():
    from fragdem.validation import suggestion
    keys = ["file", "material", "name", "scale", "max_contacts", "merge_cosine", "motion"]
    assert suggestion("move", keys) == ""          # not 'name'
    assert suggestion("scael", keys) == " (did you mean 'scale'?)"
    assert suggestion("rolling_friction", ["unresolved_fragmentation", "seed"]) == ""
    assert suggestion("youngsmodulus", ["youngsModulus"]) == " (did you mean 'youngsModulus'?)"


def test_parse_case_of_the_converted_text_without_files():
    """The case text parses on its own (parse_case: no files needed)."""
    result = convert_deck(DECKS / "every_command.deck")
    case = parse_case(result.text(), base_dir=DECKS)
    assert case.model.meshes[0].surface_velocity == [0.5, 0.0, 0.0]


def test_overlapping_atoms_of_a_data_file_start_as_in_liggghts(tmp_path):
    """Atoms 1 and 2 of the data file overlap by 0.15 mm, 7.5 % of their radius 2 mm
    (hydrogel_multicontact's file: 5.5 %); LIGGGHTS starts from them as they are. The case
    allows the next percent above (8 %), says so, and runs; by default the 1 % limit refuses
    it, naming the pair."""
    shutil.copy(DECKS / "read_data.deck", tmp_path / "read_data.deck")
    data = (DECKS / "particles.data").read_text()
    (tmp_path / "particles.data").write_text(
        data.replace("2 1 0.004 2500 0.01 0.0 0.01", "2 1 0.004 2500 0.00385 0.0 0.01"))
    result = convert_deck(tmp_path / "read_data.deck", tmp_path / "case")
    assert result.case["simulation"]["initial_overlap_tolerance"] == 0.08
    assert "overlap by up to 7.5 % of the smaller radius" in notes_by_line(result)[5].effect
    simulation, steps = fragdem.build_simulation(load_case(result.case_path),
                                                 with_outputs=False)
    simulation.run(steps)
    assert np.all(np.isfinite(simulation.particles.positions))
    text = result.case_path.read_text().replace("initial_overlap_tolerance = 0.08\n", "")
    result.case_path.write_text(text)
    with pytest.raises(fragdem.ValidationError, match=r"1 pairs of initial particles overlap "
                       r"by more than 1 % of the smaller radius \(ids \[\(1, 2\)\]"):
        fragdem.build_simulation(load_case(result.case_path), with_outputs=False)


def test_model_hooke_hysteresis_and_its_coefficients_convert_and_run(tmp_path):
    """drop.deck with the contact model of the LIGGGHTS tutorial hysteresis/in.hysteresis:
    model hooke/hysteresis, characteristicVelocity and its three per-pair coefficients become
    the case's contact model and interaction; the walls of model hooke are listed (fragdem has
    one model for pairs and walls); the case runs."""
    from fragdem import build_simulation
    text = (DECKS / "drop.deck").read_text().replace(
        "pair_style  gran model hertz tangential history",
        "fix m5 all property/global characteristicVelocity scalar 2.\n"
        "fix m6 all property/global coefficientMaxElasticStiffness peratomtypepair 1 2.\n"
        "fix m7 all property/global coefficientAdhesionStiffness peratomtypepair 1 0.2\n"
        "fix m8 all property/global coefficientPlasticityDepth peratomtypepair 1 0.05\n"
        "pair_style gran model hooke/hysteresis tangential history")
    text = text.replace("wall/gran model hertz", "wall/gran model hooke")
    deck = tmp_path / "hysteresis.deck"
    deck.write_text(text)
    result = convert_deck(deck, tmp_path / "case")
    model = result.case["contact_model"]
    assert model["normal"] == "hooke/hysteresis" and model["characteristic_velocity"] == 2.0
    [interaction] = result.case["interactions"]
    assert (interaction["max_elastic_stiffness_ratio"], interaction["adhesion_stiffness_ratio"],
            interaction["plasticity_depth"]) == (2.0, 0.2, 0.05)
    [note] = [note for note in result.notes if note.command.startswith("fix floor")]
    assert note.kind == "approximated" and "normal hooke" in note.effect
    simulation, steps = build_simulation(load_case(result.case_path), tmp_path / "out")
    assert simulation.contact_model.normal == "hooke/hysteresis"
    simulation.run(steps, progress=False)
    assert simulation.step == 200


def test_the_box_thermo_keywords_are_known_once_the_box_is_made(tmp_path):
    """variable Lx equal xhi (the settled-bed deck): LIGGGHTS' box keywords xlo ... zhi, lx,
    ly, lz and vol evaluate from create_box or read_data; before the box they are an error."""
    text = (DECKS / "drop.deck").read_text().replace(
        "create_box  1 box\n", "create_box  1 box\nvariable right equal xhi\n"
        "variable size equal lx*ly*lz/vol\n"
        "fix side all wall/gran model hertz tangential history primitive type 1 xplane "
        "${right}\nvariable one equal ${size}\n")
    deck = tmp_path / "in.box"
    deck.write_text(text)
    result = convert_deck(deck)
    planes = [wall for wall in result.case["walls"] if wall["normal"][0] != 0.0]
    assert planes == [{"type": "plane", "material": "type1", "point": [0.02, 0.0, 0.0],
                       "normal": [-1.0, 0.0, 0.0], **{k: v for k, v in planes[0].items()
                                                      if k not in ("type", "material",
                                                                   "point", "normal")}}]
    assert result.conversion.variables.number("one", "here") == 1.0
    deck.write_text(text.replace("create_box  1 box\n", "").replace(
        "region      box block", "variable early equal zhi\nfix x all wall/gran model hertz "
        "tangential history primitive type 1 zplane ${early}\nregion      box block"))
    with pytest.raises(DeckError, match="thermo keyword zhi is not known before the box"):
        convert_deck(deck)


def test_a_mesh_that_becomes_a_wall_later_has_contacts_from(tmp_path):
    """A mesh/surface that a wall/gran names only after ``run 200`` is a wall from the
    set-up force evaluation of the next run in LIGGGHTS, at the positions of step 200: the
    case's mesh has contacts_from = 200 dt, and nothing is listed about it."""
    text = (DECKS / "drop.deck").read_text()
    plate = (DECKS / "meshes" / "plate.stl").as_posix()
    text = text.replace("run         200", f"fix plate all mesh/surface file {plate} type 1\n"
                        "run 200\nfix plate_wall all wall/gran model hertz tangential history "
                        "mesh n_meshes 1 meshes plate\nrun 100")
    deck = tmp_path / "late.deck"
    deck.write_text(text)
    result = convert_deck(deck, tmp_path / "case")
    data = tomllib.loads(result.case_path.read_text())
    assert data["meshes"][0]["contacts_from"] == pytest.approx(200 * 1e-5, rel=1e-12)
    assert not [note for note in result.notes if "plate" in note.command]
    simulation, _ = fragdem.build_simulation(load_case(result.case_path), with_outputs=False)
    assert simulation.mesh_walls.meshes[0].contacts_from == data["meshes"][0]["contacts_from"]
