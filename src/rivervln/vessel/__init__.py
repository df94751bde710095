"""The USV: Otter-class 3-DOF catamaran dynamics, river current, and 20 Hz guidance and control."""

from rivervln.vessel.current import NoCurrent, RiverCurrent, UniformCurrent
from rivervln.vessel.dynamics import Catamaran, ThrusterCommand, VesselState
from rivervln.vessel.params import OtterDerived, OtterParams

__all__ = ["Catamaran", "NoCurrent", "OtterDerived", "OtterParams", "RiverCurrent", "ThrusterCommand",
           "UniformCurrent", "VesselState"]

from rivervln.vessel.control import ControllerConfig, SpeedYawController  # noqa: E402
from rivervln.vessel.drive import Trajectory, simulate  # noqa: E402
from rivervln.vessel.guidance import PathFollower  # noqa: E402

__all__ += ["ControllerConfig", "PathFollower", "SpeedYawController", "Trajectory", "simulate"]
