"""Breakage of brittle spheres after Bruchmueller et al., Powder Technology 208 (2011) 731-739.

Pure, deterministic building blocks that the contact/engine code calls when a particle breaks:

* :mod:`~fragdem.fragmentation.rng` -- counter-based random numbers per (seed, particle id,
  stream), identical in numba kernels and in vectorised numpy code;
* :mod:`~fragdem.fragmentation.size_distribution` -- breakage index t10 and the fragment size
  distribution, turned into resolved fragment spheres or into the halving-class PSD of the
  unresolved mode;
* :mod:`~fragdem.fragmentation.placement` -- where the fragment spheres are inserted inside the
  parent, their velocities, and the radius growth of inserted fragments towards their target size.
"""
