"""Exceptions users see as one-line messages (exit status in parentheses)."""


class VwsimError(Exception):
    """Base class of every error vwsim reports to the user."""

    exit_code = 1


class ConfigError(VwsimError):
    """A case or sweep file has a bad key, type or value (exit 2).

    ``key`` is the dotted key path (``vesicle.kappa_b``) or a file name.
    """

    exit_code = 2

    def __init__(self, key: str, message: str):
        self.key = key
        self.message = message
        super().__init__(f"{key}: {message}")


class MeshError(VwsimError):
    """A mesh file cannot be read or is not a closed, manifold, oriented surface (exit 2)."""

    exit_code = 2

    def __init__(self, source: str, message: str):
        self.source = source
        self.message = message
        super().__init__(f"{source}: {message}")


class UnstableSimulationError(VwsimError):
    """The integration produced non-finite values, runaway motion or an inverted triangle (exit 3)."""

    exit_code = 3

    def __init__(self, step: int, message: str):
        self.step = step
        self.message = message
        super().__init__(f"step {step}: {message} (a smaller run.dt may keep the run stable)")


class CheckpointError(VwsimError):
    """A checkpoint cannot be read or does not match the case (exit 2)."""

    exit_code = 2
