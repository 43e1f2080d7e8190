"""sim_bridge process package (see README.md in this folder)."""
