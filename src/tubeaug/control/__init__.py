"""Control: LQR, observer, tube (error-system mRPI box), the RTMPC QP and the composed expert.

Contract: :class:`tubeaug.control.base.Controller` (``reset(o0)``, ``act(o, t, X_des)``);
reference implementation: :class:`tubeaug.control.expert.RTMPCExpert`.
"""

from tubeaug.control.base import Controller
from tubeaug.control.config import ExpertConfig
from tubeaug.control.expert import ExpertRecord, RTMPCExpert
from tubeaug.control.sets import Box
from tubeaug.control.tube import Tube

__all__ = ["Box", "Controller", "ExpertConfig", "ExpertRecord", "RTMPCExpert", "Tube"]
