"""empt.detect (placeholder)."""
__all__: list = []
