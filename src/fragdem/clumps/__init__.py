"""Rigid clumps of spheres (non-spherical particles, multisphere).

  template.py   ClumpTemplate: centres and radii, mass properties of their union
  from_mesh.py  templates from a closed triangle mesh (inscribed spheres, volume error)
  rotation.py   unit quaternions, the rotations of the NO_SQUISH splitting
  integrate.py  numba kernels: loads on clumps, velocity Verlet with NO_SQUISH rotation
  arrays.py     ClumpArrays (sim.clumps): the clumps' state, their member spheres
  step.py       what a Simulation with clumps does at each stage (insertion, integration,
                neighbour exclusion groups, energies)
  damage.py     damage per particle and clump while clumps exist (nothing fragments)
  tables.py     what the PSD and event tables say while clumps exist
  orientations.py  random orientations (uniform over the rotations) for insertion
  insertion.py  filling a region with clumps that overlap nothing (random orientations)
  feed.py       ClumpFeed: clumps fed during a run
"""
from .arrays import ClumpArrays
from .from_mesh import MeshFit, template_from_mesh
from .insertion import fill_region_with_clumps
from .orientations import random_orientations
from .step import FragmentationOffWarning
from .template import ClumpTemplate

__all__ = ["ClumpArrays", "ClumpTemplate", "FragmentationOffWarning", "MeshFit",
           "fill_region_with_clumps", "random_orientations", "template_from_mesh"]
