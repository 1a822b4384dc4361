"""vwsim: cell-scale dynamics of deformable vesicles interacting with rigid particles of any shape."""
from importlib.metadata import PackageNotFoundError, version

try:  # the one place the version is written is pyproject.toml
    __version__ = version("vwsim")
except PackageNotFoundError:  # a source tree that was never installed
    __version__ = "0+unknown"
