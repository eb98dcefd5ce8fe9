"""From a discrete plan to a verified table: the paper's polynomial smoothing (``smoothing``),
time-optimal timing within velocity, acceleration and jerk limits (``timing``; its compiled
passes in ``_kernels``), torques and energy by RNEA (``dynamics``) and the dense re-check of
the timed table against collisions and every limit (``verification``).

Exports :func:`smooth`, :class:`SmoothPath`, :func:`time_path`, :class:`TimedPath`,
:func:`torques`, :func:`mechanical_energy`, :func:`verify` and :class:`Verification`.
"""

from core.motion.dynamics import mechanical_energy, torques
from core.motion.smoothing import SmoothPath, smooth
from core.motion.timing import TimedPath, time_path
from core.motion.verification import Verification, verify

__all__ = ["SmoothPath", "TimedPath", "Verification", "mechanical_energy", "smooth",
           "time_path", "torques", "verify"]
