#!/usr/bin/env python3
"""Reproduce the paper's simulations (Figures 4-8, S1-S6) through `vwsim sweep` and `vwsim analyze`.

The entry point of the documented command; the code is vwsim/validation/reproduce.py.
"""
import sys

from vwsim.validation.reproduce import main

if __name__ == "__main__":
    sys.exit(main())
