"""The experiment layer: training runs as data, between the training loops and the front ends.

    from her_lab import experiment

    jobs = experiment.plan("FetchReach-v4", ["default", "none"], seeds=[0, 1, 2], out=Path("runs/reach"))
    results = experiment.run_jobs(jobs, backend="serial")   # or "ray", or "in-process"
    summary = experiment.summarise("FetchReach-v4", jobs, Path("runs/reach"), eval_episodes=100)

- ``variants``: ``VARIANTS``, one row per named change to a preset, and ``build_config``, the
  one way from (env, preset, changes, `--set` text) to a config.
- ``jobs``: a ``Job`` is one run (env, variant, seed, run directory, config); ``plan`` lays out
  a grid; ``run_job`` trains one with its `her-lab train` command and scores its final agent.
- ``backends``: ``run_jobs`` runs a grid one after another, on Ray, or inside this process.
- ``cluster``: on a Ray cluster whose nodes share no disk, each run in a scratch folder of its
  node, its files sent to the driver's run directory as they change (a lost node costs at most
  the epoch in progress).
- ``summary``: statistics over seeds from the run directories, as a table and a plot.

`her-lab sweep` (her_lab.sweep), benchmarks/ablation.py and the notebooks' ``course.run_variants``
are calls of these.
"""

from her_lab.experiment.backends import BACKENDS, run_jobs
from her_lab.experiment.jobs import (
                                     Job,
                                     do_nothing,
                                     evaluate_final,
                                     finished,
                                     job_of_run_dir,
                                     plan,
                                     run_dir_of,
                                     run_job,
                                     run_job_in_process,
                                     train_args,
                                     train_command,
                                     variant_and_seed,
)
from her_lab.experiment.summary import LEVEL, in_table_order, plot_summary, summarise, table, with_earlier_runs
from her_lab.experiment.variants import VARIANTS, ExperimentError, Variant, build_config, parse_assignments

__all__ = ["BACKENDS", "LEVEL", "VARIANTS", "ExperimentError", "Job", "Variant", "build_config", "do_nothing",
           "evaluate_final", "finished", "in_table_order", "job_of_run_dir", "parse_assignments", "plan", "plot_summary", "run_dir_of",
           "run_job", "run_job_in_process", "run_jobs", "summarise", "table", "train_args", "train_command",
           "variant_and_seed", "with_earlier_runs"]
