"""backend.api."""
