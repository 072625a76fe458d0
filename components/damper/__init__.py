"""MR damper models (thesis Chapter 3): force laws, current tables, current lag."""
