"""The package version (a module of its own, so that any layer can read it without importing
the flat namespace of ``timebound/__init__.py``)."""

__version__ = "0.1.0"
