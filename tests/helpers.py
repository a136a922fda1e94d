"""Small builders shared by the tests."""
import ast
import importlib.util
import math
import time
from pathlib import Path

import fragdem

REPOSITORY = Path(__file__).resolve().parents[1]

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


def load_script(relative_path, name):
    """A script of the repository that is not in the package (``validation/...``,
    ``examples/...``) as a module."""
    spec = importlib.util.spec_from_file_location(name, REPOSITORY / relative_path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def wait_for_a_later_checkpoint(checkpoint, timeout=120.0):
    """Wait until ``checkpoint`` exists and has then been replaced once (a run writes its
    initial state first, and each later checkpoint replaces the file atomically, with a new
    inode): a signal sent after this arrives in the middle of the run."""
    deadline = time.monotonic() + timeout
    while not checkpoint.exists() and time.monotonic() < deadline:
        time.sleep(0.02)
    first = checkpoint.stat().st_ino
    while checkpoint.stat().st_ino == first and time.monotonic() < deadline:
        time.sleep(0.02)


def jit_functions():
    """{name: [(module path, decorator source, function node), ...]} of every numba-jitted
    function of fragdem (read from the sources)."""
    functions = {}
    for path in sorted(Path(fragdem.__file__).parent.rglob("*.py")):
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            if not isinstance(node, ast.FunctionDef):
                continue
            for decorator in node.decorator_list:
                text = ast.unparse(decorator)
                if text.split("(")[0].split(".")[-1] in ("njit", "jit"):
                    functions.setdefault(node.name, []).append((path, text, node))
    return functions
