"""Independent axisymmetric reference for the relaxed vesicle energies (docs/validation.md).

The entry point of the documented command; the code is vwsim/validation/axisymmetric_reference.py.
"""
import sys

from vwsim.validation.axisymmetric_reference import main

if __name__ == "__main__":
    sys.exit(main())
