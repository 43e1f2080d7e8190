"""In-process closed loop: sim_bridge dynamics and autopilots with the onboard controller (see README.md)."""
