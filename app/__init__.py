"""exemplar: few-shot example store, selection, augmentation and safe execution."""

__version__ = "0.1.0"
