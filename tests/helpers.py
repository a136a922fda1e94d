"""Small builders shared by the tests."""
import math


import fragdem

DENSITY = 2500.0
YOUNGS = 1e7
POISSON = 0.3


def effective_youngs(youngs=YOUNGS, poisson=POISSON):
    return 1.0 / (2.0 * (1.0 - poisson ** 2) / youngs)


def sphere_mass(radius, density=DENSITY):
    return density * 4.0 / 3.0 * math.pi * radius ** 3


def make_simulation(timestep, restitution=0.5, friction=0.5, gravity=(0.0, 0.0, 0.0),
                    threads=None, **model):
    sim = fragdem.Simulation(timestep=timestep, gravity=gravity, threads=threads)
    sim.add_material("glass", density=DENSITY, youngs_modulus=YOUNGS, poissons_ratio=POISSON)
    sim.set_interaction("glass", "glass", restitution=restitution, friction=friction)
    if model:
        sim.contact_model = fragdem.ContactModel(**model)
    return sim


def hertz_time_step(radius, speed, steps_per_contact=200, wall=False):
    mass = sphere_mass(radius)
    effective_mass = mass if wall else 0.5 * mass
    effective_radius = radius if wall else 0.5 * radius
    contact = fragdem.contact.hertz.hertz_contact_time(effective_mass, effective_radius,
                                                       effective_youngs(), speed)
    return contact / steps_per_contact, contact
