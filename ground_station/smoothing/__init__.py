"""Stage II: tension-aware SOCP trajectory optimization through the Stage I tube (paper Section IV)."""

from .pipeline import Stage2Result, smooth_path

__all__ = ["Stage2Result", "smooth_path"]
