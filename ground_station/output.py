"""Re-export of the shared run-output helpers (cable_lift_common.run_output) for ground-station modules."""

from cable_lift_common.run_output import check_writable, default_run_dir, run_dir, write_json

__all__ = ["check_writable", "default_run_dir", "run_dir", "write_json"]
