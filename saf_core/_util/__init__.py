"""Lowest layer: argument validation, the disk cache of results, the executor set-up."""
