"""What several ranks do not support yet is refused at run(), naming it (a stand-in
communicator of 2 ranks: the refusal comes before any exchange)."""
import numpy as np
import pytest

import fragdem
from fragdem.errors import ValidationError
from fragdem.operation import Operation
from fragdem.parallel import SerialCommunicator


class TwoRanks(SerialCommunicator):
    def Get_size(self):   # noqa: N802
        return 2


class Probe(Operation):
    """An operation of a user's (it would see one rank's particles)."""

    def __call__(self, simulation):
        pass


def small_simulation(**options):
    sim = fragdem.Simulation(timestep=1e-5, gravity=(0, 0, -9.81), comm=TwoRanks(), **options)
    sim.add_material("glass", density=2500.0, youngs_modulus=1e7, poissons_ratio=0.3,
                     breakage_e0_times_d=1.0, breakage_probability_param=1.0,
                     breakage_size_param=20.0)
    sim.set_interaction("glass", "glass", restitution=0.5, friction=0.5)
    sim.add_box((0, 0, 0), (0.02, 0.02, 0.02), "glass", open_top=True)
    sim.add_particles([[0.005, 0.005, 0.005], [0.012, 0.01, 0.005]], 1e-3, "glass")
    return sim


@pytest.mark.parametrize("setup, named", [
    (lambda sim: (setattr(sim, "contact_model", fragdem.ContactModel(
        normal="hertz/fragmentation/bruchmueller", unresolved_fragmentation=True)),
        sim.add_material("dissipating", density=2500.0, youngs_modulus=1e7,
                         poissons_ratio=0.3, breakage_e0_times_d=1.0,
                         breakage_probability_param=1.0, breakage_size_param=20.0,
                         energy_dissipation_coeff=0.5)),
     "energy_dissipation_coeff"),
    (lambda sim: sim.stages.append(lambda s: None), "user stages"),
    (lambda sim: sim.add_operation(Probe()), "the operation Probe"),
])
def test_refused_naming_what(setup, named, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    sim = small_simulation()
    setup(sim)
    with pytest.raises(ValidationError, match="not supported on several MPI ranks yet") as error:
        sim.run(1, progress=False)
    assert named in str(error.value)


def test_one_rank_is_the_serial_run():
    """comm of one rank (the stand-in): no decomposition, the results of comm=None."""
    first, second = small_simulation(), fragdem.Simulation(timestep=1e-5,
                                                           gravity=(0, 0, -9.81))
    first.comm = SerialCommunicator()
    second.add_material("glass", density=2500.0, youngs_modulus=1e7, poissons_ratio=0.3,
                        breakage_e0_times_d=1.0, breakage_probability_param=1.0,
                        breakage_size_param=20.0)
    second.set_interaction("glass", "glass", restitution=0.5, friction=0.5)
    second.add_box((0, 0, 0), (0.02, 0.02, 0.02), "glass", open_top=True)
    second.add_particles([[0.005, 0.005, 0.005], [0.012, 0.01, 0.005]], 1e-3, "glass")
    for sim in (first, second):
        sim.run(50, progress=False)
    assert first._decomposition is None
    assert np.array_equal(first.particles.positions, second.particles.positions)
