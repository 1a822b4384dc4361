"""The paper's reproduction and the independent references the tests compare with.

``reproduce`` (``make reproduce``: configs/paper swept and summarised), ``figure4`` (Figure 4's
prewrapped meshes and windows) and ``axisymmetric_reference`` (relaxed-vesicle energies from an
axisymmetric shape equation). Each runs from its thin entry point under scripts/ (the documented
commands) or as ``python -m vwsim.validation.<name>``; the tests import them from here. They read
configs/ and write runs/ of the repository this package sits in.
"""
