"""One router per resource; ``backend.api.main`` gathers them."""
