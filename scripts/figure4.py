"""Figure 4 of the paper, reproduced: energies against the wrapping fraction for three schemes.

The entry point of the documented command; the code is vwsim/validation/figure4.py.
"""
import sys

from vwsim.validation.figure4 import main

if __name__ == "__main__":
    sys.exit(main())
