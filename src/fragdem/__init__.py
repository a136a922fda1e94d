"""fragdem: discrete element simulation of brittle granular materials that break.

Hertz normal force and tangential history friction exactly as LIGGGHTS `model hertz`, plus
fragmentation after Bruchmueller et al., Powder Technology 208 (2011) 731-739.
"""
# first: glibc's mmap threshold fixed, so that large arrays freed go back to the system at once
# (the arrays of the imports below are made under the same setting)
from . import allocator  # noqa: F401
from . import _threads  # noqa: F401  (sets numba's threading layer before any kernel runs)
from .clumps import ClumpTemplate, FragmentationOffWarning
from .contact.model import ContactModel
from .errors import SimulationError, SimulationInterrupted, ValidationError
from .materials import Material
from .simulation import Operation, Simulation, TimestepWarning
from .stability import OverlapWarning
from .walls import CylinderWall, PlaneWall, box_walls
from .mesh import MeshWall
from .motion import ConstantVelocity, Rotation, Vibration
from .feed import Feed
from .stream import InsertionFace, StreamFeed

__version__ = "0.1.0"

__all__ = ["ClumpTemplate", "ConstantVelocity", "ContactModel", "CylinderWall", "Feed",
           "FragmentationOffWarning", "InsertionFace",
           "Material", "MeshWall", "Operation", "PlaneWall", "Rotation", "Simulation",
           "SimulationError", "SimulationInterrupted", "StreamFeed", "TimestepWarning",
           "OverlapWarning", "ValidationError", "Vibration", "box_walls", "build_simulation",
           "load_case", "parse_case", "__version__"]

# Case files from Python: fragdem.load_case("case.toml") -> Case, fragdem.build_simulation(case)
# -> (Simulation, steps). Imported when first used, so that `import fragdem` does not load the
# case reader (pydantic) for scripts that do not read case files.
_CASE_FUNCTIONS = ("build_simulation", "load_case", "parse_case")


def __getattr__(name):
    if name in _CASE_FUNCTIONS:
        from .io import case
        return getattr(case, name)
    raise AttributeError(f"module 'fragdem' has no attribute {name!r}")


def __dir__():
    return sorted(list(globals()) + list(_CASE_FUNCTIONS))
