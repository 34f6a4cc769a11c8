"""Inverse design: a chain for prescribed q or q~ values."""
