"""Parameter sections of a mission for each stage (planner, smoother, controller, simulation).

Each module holds one frozen dataclass of `schema.param` fields with the paper's
defaults (or a documented choice where the paper gives none, docs/design.md).
"""
