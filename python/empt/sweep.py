"""empt.sweep (placeholder)."""
__all__: list = []
