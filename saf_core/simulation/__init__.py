"""Exact simulation of the switched system, and basins of attraction."""
