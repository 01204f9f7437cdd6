"""vegplan's own planner plugins, registered through vegplan's entry points like any other."""
