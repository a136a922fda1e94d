"""Smoke tests of the scripts in examples/: each runs at its --small size and is checked for
physical sanity (and writes its picture)."""
import importlib.util
import warnings
from pathlib import Path

import numpy as np
import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def load(name):
    spec = importlib.util.spec_from_file_location(f"fragdem_example_{name}",
                                                  EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def run_small(name, tmp_path):
    module = load(name)
    with warnings.catch_warnings():
        warnings.simplefilter("error", category=UserWarning)   # TimestepWarning, feed warnings
        warnings.filterwarnings("ignore", module="matplotlib")
        result = module.main(out=tmp_path, small=True, threads=1, quiet=True)
    png = Path(result["png"])
    assert png.parent == tmp_path and png.read_bytes()[:8] == PNG_SIGNATURE
    return module, result


def test_drop_weight_breakage_grows_with_speed(tmp_path):
    module, result = run_small("drop_weight", tmp_path)
    fraction = result["fraction"]
    assert np.all(np.diff(result["speeds"]) > 0)
    assert np.all(np.diff(fraction) >= 0) and fraction[-1] > fraction[0]
    assert fraction[0] <= 0.1 and fraction[-1] >= 0.6
    # the closed form the package uses (binomial scatter of 16 spheres per speed)
    tested = result["tested"]
    sigma = np.sqrt(np.maximum(result["model"] * (1 - result["model"]), 0.02) / tested)
    assert np.all(np.abs(fraction - result["model"]) < 3.5 * sigma)
    assert result["final_mass"] == pytest.approx(result["initial_mass"], rel=1e-12)
    assert (tmp_path / "drop_weight.csv").is_file()


def test_rotating_drum_keeps_particles_inside(tmp_path):
    module, result = run_small("rotating_drum", tmp_path)
    sim = result["simulation"]
    positions = sim.particles.positions
    assert sim.lost_count == 0 and sim.particles.count >= result["feed_count"]
    assert np.all(result["radial"] + sim.particles.radii < module.DRUM_RADIUS * 1.001)
    assert np.all(np.abs(positions[:, 1]) < 0.5 * result["length"])
    assert float(sim.particles.masses.sum()) == pytest.approx(result["feed_mass"], rel=1e-12)
    assert result["timestep_fraction_of_rayleigh"] < 0.2
    assert np.all(np.isfinite(sim.particles.velocities))
    assert (tmp_path / "thermo.csv").is_file() and (tmp_path / "events.csv").is_file()


def test_ball_mill_draws_power(tmp_path):
    module, result = run_small("ball_mill", tmp_path)
    sim = result["simulation"]
    # the drive works against the charge: positive mean power, as is the power needed to hold
    # the charge's centre of gravity off-centre (they agree within 2 % over the default 3 s run;
    # the 0.2 s of the small run are start-up)
    assert result["mean_power"] > 0.0
    assert result["mean_gravity_power"] > 0.0
    assert sim.lost_count == 0
    radial = np.hypot(sim.particles.positions[:, 0], sim.particles.positions[:, 2])
    assert np.all(radial < module.MILL_RADIUS)
    times, edges, fractions = result["psd"]
    np.testing.assert_allclose(fractions.sum(axis=1), 1.0)
    assert len(times) >= 2
    # cumulative finer fraction never decreases with time (unresolved PSDs only get finer)
    cumulative = np.cumsum(fractions, axis=1)
    assert np.all(np.diff(cumulative, axis=0) >= -1e-12)


def test_chute_conserves_mass(tmp_path):
    module, result = run_small("chute", tmp_path)
    assert result["inserted_count"] > 20
    assert result["inserted_mass"] == pytest.approx(result["present_mass"]
                                                    + result["left_mass"], rel=1e-12)
    assert result["inserted_count"] == result["present_count"] + result["left_count"]
    sim = result["simulation"]
    lower, upper = (np.array(v) for v in module.DOMAIN)
    assert np.all((sim.particles.positions >= lower) & (sim.particles.positions <= upper))
    # lumps went down the chute, hit the plate and left below it; nothing was catapulted
    # (free fall from the feed to the bottom of the domain gives at most ~4 m/s)
    assert result["left_count"] > 0 and len(result["impacts"]) > 0
    assert np.max(np.linalg.norm(sim.particles.velocities, axis=1)) < 6.0
    assert (module.GEOMETRY / "chute.stl").is_file()
    assert (module.GEOMETRY / "impact_plate.stl").is_file()
