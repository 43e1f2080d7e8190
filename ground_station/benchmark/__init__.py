"""The paper's 50-seed planner study (`ground-station bench planners`), with OMPL planners as peers.

study.py runs the seeds in worker processes, ompl_peers.py drives OMPL inside a worker,
report.py aggregates the runs into table.md, JSON and PNG plots.
"""
