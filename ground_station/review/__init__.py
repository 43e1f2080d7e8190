"""Reviewing a run from its MCAP alone: a summary, the paper's figures, a rerun recording."""
