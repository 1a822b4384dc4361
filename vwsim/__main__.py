"""``python -m vwsim ...``: the same command line as ``vwsim ...``."""
from vwsim.cli import main

if __name__ == "__main__":  # pragma: no cover
    main(prog_name="vwsim")
