"""docs/case_file.md and docs/outputs.md are what vwsim.reference generates from the code."""
from pathlib import Path

from vwsim import reference as R
from vwsim.io.observables import COLUMNS

DOCS = Path(__file__).resolve().parents[1] / "docs"


def test_every_key_column_and_field_has_an_entry():
    assert set(R.case_keys()) == set(R.KEYS), set(R.case_keys()) ^ set(R.KEYS)
    assert set(COLUMNS) == set(R.OUTPUT_COLUMNS), set(COLUMNS) ^ set(R.OUTPUT_COLUMNS)


def test_frame_fields_are_the_simulations():
    from vwsim.assemble import build_case_meshes
    from vwsim.config import case_from_dict
    from vwsim.dynamics.simulation import Simulation

    case = case_from_dict({"vesicle": {"vertices": 162}, "particle": {"shape": "sphere", "vertices": 162}})
    sim = Simulation.from_case(case, build_case_meshes(case))
    assert set(sim.frame_data()[2]) == set(R.FRAME_FIELDS)


def test_the_committed_references_are_current():
    assert (DOCS / "case_file.md").read_text() == R.case_file_md(), "run: python -m vwsim.reference"
    assert (DOCS / "outputs.md").read_text() == R.outputs_md(), "run: python -m vwsim.reference"
