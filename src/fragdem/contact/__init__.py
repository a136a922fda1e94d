"""Contact mechanics: the Hertz normal law, tangential history friction, their composition
(:class:`ContactModel`) and the numba kernels that evaluate them for every contact."""
from .model import ContactModel

__all__ = ["ContactModel"]
