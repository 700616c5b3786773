"""Campaigns: randomized robustness studies of many runs (``wbosc campaign``).

spec.py reads and checks a campaign's TOML specification and draws each run's factors;
runner.py runs the missing runs into a campaign folder through an executor (executors.py: a
local process pool or a Ray cluster) and writes each result as it arrives; report.py turns the
results table into summary.json (success rates with Wilson intervals) and index.html.
"""
