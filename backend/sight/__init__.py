"""backend.sight."""
