"""Tables and plots of finished (and unfinished) runs and sweeps: ``vwsim analyze``.

    from vwsim.analysis import summarize_runs, format_table, make_plots

    rows = summarize_runs(["runs/example_sweep"], units="physical")
    print(format_table(rows, "markdown"))
    make_plots(["runs/example_sweep"], "figures")

``make_plots`` imports matplotlib (Agg backend) only when called.
"""
from vwsim.analysis.tables import (CHI_MARKS, FULL_AT, KAPPA_B_REF, UNWRAPPED_BELOW, filter_rows, format_table,
                                   load_runs, phase_table, sort_rows, summarize, summarize_runs, varied_keys)


def make_plots(paths, outdir, *, units="sim", snapshot_times=None):
    """Write the PNGs of :mod:`vwsim.analysis.plots` for the runs under ``paths``; return their paths."""
    from vwsim.analysis.plots import make_plots as _make_plots

    return _make_plots(paths, outdir, units=units, snapshot_times=snapshot_times)


__all__ = ["CHI_MARKS", "FULL_AT", "KAPPA_B_REF", "UNWRAPPED_BELOW", "filter_rows", "format_table", "load_runs",
           "make_plots", "phase_table", "sort_rows", "summarize", "summarize_runs", "varied_keys"]
