"""The model: chain, forcing, modal data and the checks of both."""
