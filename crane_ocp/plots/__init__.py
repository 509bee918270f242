"""Matplotlib figures, one module per topic; every function returns the Figure and saves
it when given a path."""
