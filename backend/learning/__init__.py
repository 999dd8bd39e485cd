"""backend.learning."""
