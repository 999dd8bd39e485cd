"""backend.services."""
