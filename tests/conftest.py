"""Test-session set-up: built and relaxed meshes are cached in a temporary folder, not in ~/.cache."""
import os

import pytest


@pytest.fixture(scope="session", autouse=True)
def _mesh_cache(tmp_path_factory):
    if "VWSIM_CACHE" not in os.environ:
        os.environ["VWSIM_CACHE"] = str(tmp_path_factory.mktemp("vwsim-cache"))
    yield
