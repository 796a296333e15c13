"""One exception hierarchy for the project; third-party errors are wrapped at the boundary."""


class BtGraspError(Exception):
    """Root of every error this project raises on purpose."""


class ConfigError(BtGraspError):
    """A configuration file or value is wrong; the message names the key."""


class InputError(BtGraspError):
    """Bad user input (a file, an argument); the message names what was wrong."""


class DriverError(BtGraspError):
    """A driver could not do what it was asked (connection, protocol, timeout)."""


class PlanningError(BtGraspError):
    """A planner was given input it cannot work with (not a domain failure)."""
