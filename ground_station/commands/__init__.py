"""One module per `ground-station` subcommand; each exposes `register(subparsers)`.

cli.py discovers the modules here, so adding a command never touches cli.py.
"""
