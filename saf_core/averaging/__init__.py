"""The averaged slow flow (eqs. 2, 12), its phase averages, axial cycles, critical points and stability maps."""
