"""The plant's physical components, one per file (docs/architecture.md, "Writing a component")."""

__all__ = []
