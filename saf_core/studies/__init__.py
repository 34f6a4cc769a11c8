"""Studies over many chains: sweeps, their stores, simulated maps."""
