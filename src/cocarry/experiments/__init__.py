"""Reproductions of the thesis experiments and new comparisons."""
