"""The control-path deviations around a controller, in their one order (issue 12).

Each is documented in its own module and is off unless given: the policy damping
(:mod:`myocollab.control.damping`) innermost, on the controller's command; then the descent
deadband (:mod:`myocollab.control.deadband`) and, outermost, the force low-pass
(:mod:`myocollab.control.lowpass`) on the force the controller sees. So the low-pass acts before
the deadband, and the damping sees the force after both. ``assembly compare`` and the runtime's
``build_controller`` both wrap through :func:`wrap_controller`.
"""

from __future__ import annotations

from typing import Any

from myocollab.control.baselines import AdaptiveAdmittanceController
from myocollab.control.damping import DampedController
from myocollab.control.deadband import DeadbandController, DescentDeadband
from myocollab.control.lowpass import ForceLowPass, LowPassController

__all__ = ["wrap_controller"]


def wrap_controller(ctl: Any, descent_deadband: DescentDeadband | None = None,
                    force_lowpass: ForceLowPass | None = None,
                    damping: tuple[AdaptiveAdmittanceController, float] | None = None) -> Any:
    """``ctl`` with the deviations that are on: ``damping = (adc, scale)`` on its command, then the
    force through the deadband, then through the low-pass (the module docstring). None of them: ``ctl``."""
    if damping is not None:
        ctl = DampedController(ctl, damping[0], damping[1])
    if descent_deadband is not None:
        ctl = DeadbandController(ctl, descent_deadband)
    if force_lowpass is not None:
        ctl = LowPassController(ctl, force_lowpass)
    return ctl
