"""fragdem against LIGGGHTS 3.8, step for step.

`tests/data/liggghts/*.json` hold small cases and what LIGGGHTS 3.8.0 (Debian package) computed
for them: positions, velocities, angular velocities, forces and torques every few steps (written
by `python validation/liggghts_reference.py --write`, which also translates each case into a
LIGGGHTS input deck and into a fragdem simulation). Each test builds the same case in fragdem,
from the same file, and compares. The two codes compute the same formulas in the same order up
to the rounding of fused multiply-adds, so they agree to 1e-15..1e-10 of each quantity's largest
value in these cases (the box of 27 spheres, where collisions amplify rounding differences, to
2e-9 after 10,000 steps); the tolerance is 1e-8. Checked by changing the physics on purpose: a
restitution coefficient 1 % off, a Poisson's ratio of 0.29 instead of 0.3, or limitForce or
tangential_damping switched each moved eight to ten of the ten cases by 5e-8 to 5e-3 of the
largest value, and a friction 1 % off (glass-glass and glass-ore) the six cases with such pair
contacts; a belt 1 % faster or a turntable 1 % slower failed their cases at 4e-5 and 3e-8;
keeping the spring of a contact that opened (as LIGGGHTS 3.8 does while the pair stays in its
neighbour list) failed pyramid_reopening (with the larger skin) and periodic_crossing.

The cases of the other sub-models (model hooke, tangential no_history, rolling_friction cdt,
epsd and epsd2, cohesion sjkr and sjkr2; `generator.SUB_MODEL_CASES`) are as sensitive: run
again in LIGGGHTS with one coefficient 1 % off (characteristicVelocity, the friction of a
no_history case, coefficientRollingFriction, coefficientRollingViscousDamping,
cohesionEnergyDensity), each moved by 1.5e-3 to 0.2 of the largest value, and with its rolling
or cohesion model switched off by 0.15 to 3.6.

The four cases of model hooke/hysteresis were checked by breaking fragdem's model on purpose:
without the lowering of the largest overlap on the adhesive branch, or with Luding's formula
for it (k2 held fixed), hysteresis_adhesive_pair fails; with delta*_max from R* instead of 2 R*
all four fail; without the elastic regime beyond delta*_max, hysteresis_pair_impacts fails;
with limitForce applied to the model, hysteresis_plane_walls (limitForce on) fails.

The model hertz/fragmentation/bruchmueller with materials that cannot break must give the same
numbers: its force law is that of model hertz (seed document); so the hertz cases also run with
it, the hooke cases with hooke only.
"""
import json
from pathlib import Path

import numpy as np
import pytest

from helpers import load_script

REFERENCE_FOLDER = Path(__file__).resolve().parent.parent / "data" / "liggghts"
REFERENCES = sorted(REFERENCE_FOLDER.glob("*.json"))


def _load_generator():
    """validation/liggghts_reference.py: the cases, and how fragdem builds them."""
    return load_script("validation/liggghts_reference.py", "liggghts_reference")


generator = _load_generator()
# columns of a reference frame (after the id) and of fragdem's state compared with them
GROUPS = {"position": slice(1, 4), "velocity": slice(4, 7), "angular velocity": slice(7, 10),
          "force": slice(10, 13), "torque": slice(13, 16)}
TOLERANCE = 1e-8


def test_the_reference_cases_are_there():
    assert {path.stem for path in REFERENCES} >= {
        "pair_oblique", "pair_limit_force", "planes_sliding_rolling", "mesh_floor_and_wall",
        "pyramid_rolling_apart", "pyramid_reopening", "box_of_spheres", "conveyor_belt",
        "turntable_mesh", "periodic_crossing"} | set(generator.SUB_MODEL_CASES) \
        | set(generator.CYLINDER_CASES)


def test_every_sub_model_has_pair_plane_and_mesh_cases():
    """Each normal, tangential, rolling-friction and cohesion model other than the defaults is
    checked against LIGGGHTS in particle-particle and plane-wall contacts, and the rolling and
    cohesion models and hooke/hysteresis (whose history the mesh slots carry) also on a
    triangle mesh."""
    seen = {}
    for path in REFERENCES:
        case = json.loads(path.read_text())["case"]
        contact = generator.contact_settings(case)
        kinds = set()
        if len(case["particles"]) > 1:
            kinds.add("pair")
        kinds |= {"mesh" if "vertices" in wall else "cylinder" if "cylinder" in wall
                  else "plane" for wall in case["walls"]}
        for slot, model in contact.items():
            if slot != "characteristic_velocity":
                seen.setdefault((slot, model), set()).update(kinds)
    for slot, models in {"normal": ["hooke", "hooke/hysteresis"], "tangential": ["no_history"],
                         "rolling_friction": ["cdt", "epsd", "epsd2"],
                         "cohesion": ["sjkr", "sjkr2"]}.items():
        for model in models:
            wanted = {"pair", "plane"} | ({"mesh"} if slot in ("rolling_friction", "cohesion")
                                          or model == "hooke/hysteresis" else set())
            assert wanted <= seen.get((slot, model), set()), (slot, model)


def test_the_stored_cases_are_those_of_the_generator():
    """The files hold the cases `validation/liggghts_reference.py` defines (rerun it with
    --write after changing one)."""
    for path in REFERENCES:
        stored = json.loads(path.read_text())
        assert stored["case"] == json.loads(json.dumps(generator.CASES[path.stem])), path.stem
        assert stored["columns"] == list(generator.COLUMNS)
        assert "LIGGGHTS" in stored["liggghts"]


def _case_and_normal_models():
    """(path, normal model) of every reference case: its own normal model, and for the hertz
    cases also hertz/fragmentation/bruchmueller."""
    runs = []
    for path in REFERENCES:
        normal = generator.contact_settings(json.loads(path.read_text())["case"])["normal"]
        for model in [normal] + (["hertz/fragmentation/bruchmueller"] if normal == "hertz"
                                 else []):
            runs.append(pytest.param(path, model, id=f"{path.stem}-{model}"))
    return runs


@pytest.mark.parametrize("skin", ["of the case", "a quarter diameter"])
@pytest.mark.parametrize("path, normal", _case_and_normal_models())
def test_trajectory_matches_liggghts(path, normal, skin):
    """The same numbers with the case's neighbour skin and with a quarter of the smallest
    diameter: fragdem's results do not depend on the skin. (LIGGGHTS' do, where a contact
    opens and closes again: see pyramid_reopening, whose skin is 10 nm.)"""
    record = json.loads(path.read_text())
    case = record["case"]
    skin_length = (None if skin == "of the case"
                   else 0.25 * min(particle["diameter"] for particle in case["particles"]))
    frames = {int(step): np.asarray(rows) for step, rows in record["frames"].items()}
    every_frame = np.stack(list(frames.values()))
    scales = {group: float(np.abs(every_frame[:, :, columns]).max())
              for group, columns in GROUPS.items()}
    scales["position"] = max(particle["diameter"] for particle in case["particles"])
    box_length = np.subtract(case["box"][1], case["box"][0])
    periodic = np.asarray(case.get("periodic", [False] * 3), dtype=float)
    sim = generator.build_simulation(case, normal, skin_length)
    done = 0
    compared = 0
    for step in sorted(frames):
        reference = frames[step]
        if step > done:
            sim.run(step - done, progress=False)
            done = step
        mine = generator.state_by_id(sim, reference[:, 0])
        for group, columns in GROUPS.items():
            if step == 0 and group in ("force", "torque"):
                continue   # LIGGGHTS' set-up forces; fragdem evaluates them at its first step
            mine_columns = slice(columns.start - 1, columns.stop - 1)
            difference = mine[:, mine_columns] - reference[:, columns]
            if group == "position":
                # on a periodic axis the two codes may wrap a particle at the face differently
                difference -= box_length * np.rint(difference / box_length) * periodic
            deviation = float(np.abs(difference).max())
            assert deviation <= TOLERANCE * scales[group], (
                f"{path.stem}, step {step}: {group} differs from LIGGGHTS by {deviation:.3g}, "
                f"{deviation / scales[group]:.3g} of its largest value {scales[group]:.3g}")
            compared += 1
    assert sim.step == case["steps"]
    assert compared == 5 * len(frames) - 2
