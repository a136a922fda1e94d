"""fragdem convert: LIGGGHTS decks written for these tests, converted and compared with case
files written by hand (tests/data/decks)."""
from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from fragdem.cli import main
from fragdem.convert import DeckError, convert_deck
from fragdem.convert.assemble import supported
from fragdem.io.case import load_case, parse_case

DECKS = Path(__file__).resolve().parents[1] / "data" / "decks"
#: the case features this branch's reader may lack, switched off for comparisons
PLAIN = {"cylinder": False, "stream": False, "feed_caps": False}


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
    result = convert_deck(DECKS / "every_command.deck", tmp_path, features=PLAIN)
    converted = load_case(result.case_path)
    by_hand = load_case(DECKS / "every_command.toml")
    mine = model_of(converted)
    stream = mine["feeds"].pop(1)     # (the stream in a plain feed: its own test below)
    assert stream["mass_rate"] == 0.02
    assert_same(mine, model_of(by_hand))
    # the mesh is copied beside the case, with a relative path
    assert converted.model.meshes[0].file == "meshes/plate.stl"
    assert (tmp_path / "meshes" / "plate.stl").read_bytes() == \
        (DECKS / "meshes" / "plate.stl").read_bytes()
    # what it could not express is said, with the deck's line numbers
    notes = notes_by_line(result)
    assert notes[10].kind == "approximated" and "first" in notes[10].effect   # index 400 800
    assert notes[38].kind == "untranslated" and "cylinder" in notes[38].effect
    assert any(note.line == 55 and note.kind == "approximated" and "stream" in note.effect
               for note in result.notes)


def test_the_converted_case_records_its_notes(tmp_path):
    result = convert_deck(DECKS / "every_command.deck", tmp_path, features=PLAIN)
    case = load_case(result.case_path)
    assert case.model.conversion.source == "every_command.deck"
    recorded = [(note.line, note.kind) for note in case.model.conversion.notes]
    assert recorded == [(note.line, note.kind) for note in result.notes]
    text = result.case_path.read_text()
    assert "# line 38 (untranslated): fix tube all wall/gran" in text


def test_cylinder_walls_and_stream_feeds_follow_the_contract(tmp_path):
    """Where the case reader has cylinder walls and stream feeds, the translation uses them
    (checked on the TOML text: this reader may not have them)."""
    result = convert_deck(DECKS / "every_command.deck", tmp_path,
                          features={"cylinder": True, "stream": True, "feed_caps": True})
    document = tomllib.loads(result.case_path.read_text())
    cylinder = document["walls"][2]
    assert cylinder == {"type": "cylinder", "material": "type2", "axis": "z", "radius": 0.05,
                        "point": [0.05, 0.05, 0.0], "name": "tube"}
    stream = document["feeds"][1]
    assert stream["mode"] == "stream" and stream["face"] == {"file": "meshes/face.stl"}
    assert stream["extrude_length"] == 0.01 and stream["velocity"] == [0.0, 0.0, -1.0]
    assert stream["mass_rate"] == 0.02 and stream["max_count"] == 300
    assert "region" not in stream and "every" not in stream
    assert (tmp_path / "meshes" / "face.stl").is_file()


def test_a_stream_without_stream_feeds_fills_the_box_above_its_face(tmp_path):
    result = convert_deck(DECKS / "every_command.deck", tmp_path, features=PLAIN)
    feed = result.case["feeds"][1]
    # the face at z = 0.08, the velocity down: the particles come from 1 cm above it; all_in
    # no keeps the centres there, so the box grows by the largest radius (3 mm)
    region = feed["region"]
    np.testing.assert_allclose(region["lower"], [0.017, 0.017, 0.077], rtol=1e-12)
    np.testing.assert_allclose(region["upper"], [0.083, 0.083, 0.093], rtol=1e-12)
    # a packet of 1 cm at 1 m/s every 1e-2 / 1 / 1e-5 steps
    assert feed["every"] == 1000
    # nparticles 300 at 0.02 kg/s: the end time at which the mass rate brought 300 particles
    masses = 2500 * math.pi / 6 * np.array([0.004, 0.006]) ** 3
    number = np.array([0.4, 0.6]) / masses
    mean_mass = float(np.sum(number * masses) / number.sum())
    assert feed["end_time"] == pytest.approx(300 * mean_mass / 0.02, rel=1e-12)


def test_variables_are_evaluated(tmp_path):
    result = convert_deck(DECKS / "every_command.deck", features=PLAIN)
    case = result.case
    assert case["domain"]["upper"] == [0.1, 0.1, 0.2]       # ${side}, $(2*v_side)
    assert case["walls"][0]["name"] == "floor"
    assert case["feeds"][0]["region"]["base_center"] == [0.05, 0.05, 0.12]   # ${half}
    assert case["simulation"]["timestep"] == 1e-5           # timestep ${dtime}
    assert case["simulation"]["steps"] == 400 + 600 + 400   # run ${runs}, run 1000 upto


def test_unsupported_commands_are_listed_and_the_rest_converted(tmp_path):
    result = convert_deck(DECKS / "unsupported.deck", tmp_path)
    listed = {(note.line, note.kind) for note in result.notes if note.kind != "ignored"}
    assert listed == {(11, "untranslated"),     # thermalConductivity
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
    (("timestep    1e-5", ""), "no a timestep command"),
    (("run         200", ""), "a run command"),
    (("model hertz tangential history\n", "model jkr tangential history\n"),
     "fragdem has the normal models"),
    (("particles_in_region 20", "particles_in_region 20 region nowhere"),
     "region 'nowhere' is not defined"),
    (("fix m1 all property/global youngsModulus peratomtype 1e7\n", ""),
     "youngsModulus is required"),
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
    groups = convert_deck(deck, features=PLAIN).case["particles"]
    # equal masses of two densities: twice the number of the lighter spheres
    assert [group["insert"]["count"] for group in groups] == [13, 7]
    assert [group["material"] for group in groups] == ["type1", "type2"]


def test_this_branch_reports_its_features():
    assert supported("cylinder") in (True, False)
    with pytest.raises(KeyError):
        supported("teleport")


def test_did_you_mean_only_for_close_names():
    from fragdem.validation import suggestion
    keys = ["file", "material", "name", "scale", "max_contacts", "merge_cosine", "motion"]
    assert suggestion("move", keys) == ""          # not 'name'
    assert suggestion("scael", keys) == " (did you mean 'scale'?)"
    assert suggestion("rolling_friction", ["unresolved_fragmentation", "seed"]) == ""
    assert suggestion("youngsmodulus", ["youngsModulus"]) == " (did you mean 'youngsModulus'?)"


def test_parse_case_of_the_converted_text_without_files():
    """The case text parses on its own (parse_case: no files needed)."""
    result = convert_deck(DECKS / "every_command.deck", features=PLAIN)
    case = parse_case(result.text(), base_dir=DECKS)
    assert case.model.meshes[0].surface_velocity == [0.5, 0.0, 0.0]
