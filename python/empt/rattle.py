"""empt.rattle (placeholder)."""
__all__: list = []
