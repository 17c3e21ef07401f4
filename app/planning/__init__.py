"""Planning: the paper's cost field, A*, the Planner that ties scene, search and motion together, and export."""
