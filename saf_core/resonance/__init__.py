"""Resonant slow flow of near-commensurate mode pairs, locked states and the near-resonance screen."""
