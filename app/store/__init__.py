"""Persistence: SQLAlchemy models, engine/session helpers and the example repository."""
