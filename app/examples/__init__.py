"""Pools and examples: the write path (validation, embeddings, de-duplication), listing,
import/export and the built-in seed pools."""
