"""The ground station's run-time parts: what it does while a mission flies."""
