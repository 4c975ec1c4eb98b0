"""The package's exceptions: one base class; each names what was given and what was expected."""


class IvrPinError(Exception):
    """Base class of every error that ivr-pin raises on purpose."""


class InputError(IvrPinError, ValueError):
    """An argument has the wrong shape, type or value (NaN, infinity, out of range)."""


class UnknownFrameError(IvrPinError, KeyError):
    """A frame name that the robot model does not have."""

    def __str__(self) -> str:
        # KeyError would print the message quoted, as if it were the key.
        return str(self.args[0]) if self.args else ""


class UrdfError(IvrPinError):
    """A URDF file that is missing, malformed or not a robot this package can use."""


class TrajectoryError(IvrPinError, ValueError):
    """A trajectory or scenario file that is malformed: the message names the file and the key."""


class CameraFileError(IvrPinError, ValueError):
    """A camera-model file that is missing or malformed: the message names the file and the key."""


class SimulationError(IvrPinError):
    """A request the simulated world cannot carry out (unknown camera, bad render size, ...)."""
