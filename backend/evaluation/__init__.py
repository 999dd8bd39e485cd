"""backend.evaluation."""
