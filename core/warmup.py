"""Every compiled kernel of ``core``, compiled (or loaded from the cache) at once: the
install step and each worker's start pay for it, not the first request. Each package lists
its own kernels in its ``warm_up``; this module only calls them, lowest layer first."""

from __future__ import annotations

from core.collision import _kernels as collision_kernels
from core.model import _kernels as model_kernels
from core.model._kernels import sample_chain
from core.motion import _kernels as motion_kernels
from core.search import _kernels as search_kernels
from core.search import lattice_search

__all__ = ["KERNEL_MODULES", "warm_up"]

#: The modules that hold compiled kernels, lowest layer first.
KERNEL_MODULES = (model_kernels, collision_kernels, search_kernels, motion_kernels,
                  lattice_search)


def warm_up() -> None:
    """Compile or load every kernel with the argument types its callers use."""
    model_kernels.warm_up()
    collision_kernels.warm_up()
    search_kernels.warm_up()
    motion_kernels.warm_up()
    lattice_search.warm_up(sample_chain())
