"""Tools for run directories: summarise one (summarize_run, take_off), compare two
bit for bit (compare_runs), ship a checkpoint into assets/ (ship_checkpoint).

Run each from the repository root as a module, e.g. ``python -m benchmarks.tools.compare_runs``.
"""
