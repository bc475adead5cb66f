"""See the package docstring of anchor."""
