"""onboard process package (see README.md in this folder)."""
