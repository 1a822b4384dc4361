"""scripts/results.py: thinning of observables, and the verdict of a claim from its jobs."""
import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _results():
    spec = importlib.util.spec_from_file_location("results", ROOT / "scripts" / "results.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["results"] = mod  # dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


def test_thin_rows_keeps_the_header_every_fifth_time_unit_and_the_last_row():
    rp = _results()
    rows = [["step", "time", "x"]] + [[str(k), f"{0.5 * k:g}", str(k)] for k in range(0, 25)]  # t = 0 .. 12
    kept = rp.thin_rows(rows, 5.0)
    assert kept[0] == ["step", "time", "x"]
    assert [r[1] for r in kept[1:]] == ["0", "5", "10", "12"]


def _job(rp, engulfed, coverage, **case):
    sections = {}
    for dotted, v in case.items():
        sec, key = dotted.split("__")
        sections.setdefault(sec, {})[key] = v
    final = {"engulfed": engulfed, "coverage": coverage, "wrapping_fraction": coverage, "rotation_angle": 0.0,
             "time": 100.0}
    return rp.Job("fig6", f"job{len(case)}{coverage}", sections, {"status": "completed", "final": final})


def test_verdicts_count_engulfed_deep_and_missing_jobs():
    rp = _results()
    side = dict(particle__shape="rod", particle__orientation="side")
    claim = next(c for c in rp.CLAIMS if c.label.startswith("Fig. 6: side-wise rod fully wrapped"))
    full = [_job(rp, 1, 0.97, adhesion__u_mod=u, **side) for u in (6.0, 8.0, 10.0)]
    assert rp.verdict(claim.pick(full), claim.expected) == "reproduced"
    one_deep = full[:2] + [_job(rp, 0, 0.94, adhesion__u_mod=10.0, **side)]
    assert rp.verdict(claim.pick(one_deep), claim.expected) == "partly (2 of 3, 1 deep-wrapped with the neck open)"
    none = [_job(rp, 0, 0.5, adhesion__u_mod=u, **side) for u in (6.0, 8.0)]
    assert rp.verdict(claim.pick(none), claim.expected) == "not reproduced (2 of 3 run)"
    assert rp.verdict(claim.pick([]), claim.expected) == "not run"
    # a claim of partial wrapping: an engulfed job contradicts it
    tip6 = next(c for c in rp.CLAIMS if c.label.startswith("Fig. 6: tip-wise rod not fully wrapped"))
    tip = dict(particle__shape="rod", particle__orientation="tip", adhesion__u_mod=6.0)
    assert rp.verdict(tip6.pick([_job(rp, 0, 0.3, **tip)]), 1) == "reproduced"
    assert rp.verdict(tip6.pick([_job(rp, 1, 0.96, **tip)]), 1) == "not reproduced"


def test_validation_doc_verdict_table_is_the_one_the_committed_results_give():
    # docs/validation.md's verdict table and docs/results/verdicts.md are generated from docs/results/;
    # a hand edit of either, or a result collected without regenerating them, fails here.
    rp = _results()
    table = rp.verdict_table(rp.load_jobs())
    text = rp.VALIDATION.read_text()
    block = text.split(rp.BEGIN, 1)[1].split(rp.END, 1)[0]
    assert block == "\n" + table
    assert (rp.RESULTS / "verdicts.md").read_text().endswith(table)
