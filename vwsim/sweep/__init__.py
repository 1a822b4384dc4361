"""``vwsim sweep``: a parameter grid expanded into independent jobs, run locally or on Slurm.

A sweep file (TOML) has four top-level keys:

    base = "case.toml"         # a case file relative to the sweep file, or an inline [base] table
    [grid]                     # cartesian product over dotted case keys
    "adhesion.u_mod" = [2.0, 4.0]
    [zip]                      # lists advanced together (all the same length)
    [slurm]                    # sbatch settings (see SlurmSettings)

Every point is validated as a full case before anything is written. Each point becomes a
job folder ``<slug>-<hash>`` in the sweep folder: the slug names the varied values, the
hash (the first six hex digits of the job id) is an md5 of the resolved case without
``run.name`` and ``run.steps``, so equal parameters always land in the same folder and
raising ``run.steps`` extends the existing jobs instead of starting new ones. Unless the
sweep varies ``run.seed``, each job's seed is derived from the base seed and its job id.

What happens to a job is read from its folder (summary.json, checkpoint.h5): a new job
runs from the start, an interrupted or shorter one resumes, a completed or unstable one
is skipped. ``manifest.csv`` in the sweep folder lists every job of the current grid.

The modules: ``sweep_file`` (the file and its jobs), ``jobs`` (job folders, the plan, the
manifest), ``local`` (running jobs here), ``slurm`` (a job array), ``command`` (``vwsim sweep``).
Their public names are imported here.
"""

from vwsim.sweep.sweep_file import (  # noqa: F401
    derive_seed, HASH_CHARS, Job, load_sweep, parse_slurm, SLUG_CHARS, SLURM_KEYS, SlurmSettings,
    Sweep, SWEEP_KEYS,
)
from vwsim.sweep.jobs import (  # noqa: F401
    job_state, job_table, JobRun, plan, prepare, write_manifest,
)
from vwsim.sweep.local import (  # noqa: F401
    available_cores, EXIT_INTERRUPTED, EXIT_UNSTABLE, job_environment, job_threads, run_command,
    run_local,
)
from vwsim.sweep.slurm import (  # noqa: F401
    slurm_script, SLURM_SIGNAL_LEAD_S, submit, SubmitError,
)
from vwsim.sweep.command import (  # noqa: F401
    sweep_main,
)
