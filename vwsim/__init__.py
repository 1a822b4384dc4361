"""vwsim: cell-scale dynamics of deformable vesicles interacting with rigid particles of any shape."""

__version__ = "0.1.0"
