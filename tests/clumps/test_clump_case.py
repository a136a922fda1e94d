"""[[clumps]] in case files."""
import numpy as np
import pytest

import fragdem
from fragdem.clumps import random_orientations
from fragdem.io.case import build_simulation, parse_case

CASE = """
[simulation]
timestep = 1e-6
steps = 10
gravity = [0.0, 0.0, -9.81]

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
type = "plane"
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
material = "glass"

[[clumps]]
material = "glass"
centres = [[-5e-4, 0.0, 0.0], [5e-4, 0.0, 0.0], [0.0, 6e-4, 0.0]]
radii = [1e-3, 1e-3, 8e-4]
positions = [[0.0, 0.0, 0.01], [0.004, 0.0, 0.01]]
velocity = [0.0, 0.0, -0.5]
angular_velocity = [0.0, 0.0, 3.0]
"""


def test_a_case_file_makes_its_clumps():
    case = parse_case(CASE + "random_orientations = 7\n")
    sim, steps = build_simulation(case)
    assert steps == 10 and sim.clumps.count == 2 and sim.particles.count == 6
    # (divided by their norm once more by add_clumps: the last bit may differ)
    assert np.allclose(sim.clumps.orientations, random_orientations(2, 7), rtol=0, atol=1e-15)
    assert np.allclose(sim.clumps.velocities, [[0, 0, -0.5]] * 2, rtol=0, atol=0)
    assert np.array_equal(sim.clumps.angular_velocities, [[0, 0, 3.0]] * 2)
    template = fragdem.ClumpTemplate(centres=[[-5e-4, 0, 0], [5e-4, 0, 0], [0, 6e-4, 0]],
                                     radii=[1e-3, 1e-3, 8e-4])
    assert sim.clumps.masses[0] == template.mass(2500.0)
    sim.run(steps)
    assert sim.step == 10


def test_given_orientations_are_used():
    turn = [0.0, 1.0, 0.0, 0.0]
    case = parse_case(CASE + f"orientations = [{turn}, [1.0, 0.0, 0.0, 0.0]]\n")
    sim, _ = build_simulation(case)
    assert np.array_equal(sim.clumps.orientations, [turn, [1.0, 0.0, 0.0, 0.0]])


@pytest.mark.parametrize("extra, message", [
    ("orientations = [[1.0, 0.0, 0.0, 0.0]]\n", r"clumps\[0\].orientations has 1 entries: "
                                                r"must have one per position \(2\)"),
    ("orientations = [[1.0, 0.0, 0.0, 0.0], [2.0, 0.0, 0.0, 0.0]]\n",
     r"clumps\[0\].*orientations\[1\].*norm 2"),
    ("random_orientations = 1\norientations = [[1.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]]\n",
     "at most one of orientations and random_orientations"),
])
def test_bad_clump_groups_are_refused_naming_the_key(extra, message):
    with pytest.raises(fragdem.ValidationError, match=message):
        build_simulation(parse_case(CASE + extra))


def test_a_clump_group_with_a_bad_shape_is_refused():
    bad = CASE.replace("radii = [1e-3, 1e-3, 8e-4]", "radii = [1e-3, 1e-3]")
    with pytest.raises(fragdem.ValidationError, match=r"clumps\[0\].radii has 2 values"):
        build_simulation(parse_case(bad))
    negative = CASE.replace("radii = [1e-3, 1e-3, 8e-4]", "radii = [1e-3, 1e-3, -8e-4]")
    with pytest.raises(fragdem.ValidationError, match=r"clumps\[0\].radii"):
        parse_case(negative)
