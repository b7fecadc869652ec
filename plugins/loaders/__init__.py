"""Scene sources that read datasets researchers have on disk."""

SPECS: list = []
