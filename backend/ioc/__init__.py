"""backend.ioc."""
