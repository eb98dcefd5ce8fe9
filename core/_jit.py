"""The decorator every compiled kernel of ``core`` is made with (Numba, cached on disk).

Kernels live beside the code that calls them (each package's ``_kernels.py``, or the module
itself); :func:`core.warmup.warm_up` compiles them all. Every kernel has a plain counterpart
it is tested against (the same algorithm, the same results up to rounding). Compiled code is
cached on disk beside each module, or where ``NUMBA_CACHE_DIR`` points, so a process pays the
compilation (a second or two) only the first time.

Numba checks a cached kernel against its own file only: a kernel that calls one from another
module keeps the old machine code after that one changes. After editing a kernel, delete the
caches (``find core -name '*.nb[ic]' -delete``) or set ``NUMBA_CACHE_DIR`` to a new folder.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, cast

from numba import njit

__all__ = ["compiled"]

#: Numba's decorator, compiled code cached on disk; typed for the checker as what it gives.
compiled = cast(Callable[[Callable[..., Any]], Callable[..., Any]], njit(cache=True))
