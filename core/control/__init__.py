"""The paper's last step: control laws for the drives from the timed table (``laws``: computed
torque, PD with gravity compensation, gains from a bandwidth and a damping ratio) and the
closed loop simulated under a declared mismatch, with the safety check of the motion it makes
(``simulation``).

Exports :class:`ControlLaw`, :class:`ControlOptions`, :class:`Gains`, :func:`synthesise`,
:class:`Reference`, :func:`simulate`, :func:`assess` and their results.
"""

from core.control.laws import ControlLaw, ControlOptions, Gains, synthesise
from core.control.simulation import Reference, SafetyReport, Simulated, assess, simulate

__all__ = ["ControlLaw", "ControlOptions", "Gains", "Reference", "SafetyReport", "Simulated",
           "assess", "simulate", "synthesise"]
