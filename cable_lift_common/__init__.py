"""Shared by all three processes: SO(3)/S^2 maths, frames, world and clearance, system model,
system volume, mission schema and the payload reference type. Depends on no process package."""
