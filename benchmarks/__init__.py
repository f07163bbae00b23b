"""Measurements of her_lab (throughput, time to success, ablations, A/Bs), with their results
in RESULTS.md and results/; the tools that summarise, compare and ship runs are in tools/.

Run each from the repository root as a module, e.g. ``python -m benchmarks.throughput``.
"""
