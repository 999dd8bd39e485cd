"""backend.store."""
