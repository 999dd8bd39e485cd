"""backend.planning."""
