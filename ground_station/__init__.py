"""Ground-station process: the user's CLI, mission files, Stage I planning and Stage II smoothing."""
