"""Road inputs (thesis Section 8.1, ISO 8608) and the controller's preview."""
