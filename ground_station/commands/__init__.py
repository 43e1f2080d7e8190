"""One module per `ground-station` subcommand; each exposes `register(subparsers)`.

cli.py discovers the modules here, so adding a command never touches cli.py. A module imports at its top only
what `register` needs; its `run` imports the work (numba's kernels through the mission loader, the pipeline,
rerun, matplotlib: up to a second or two), so `--help`, a refused flag and a misspelt command answer at once.
"""
