"""Warp kernels of QuietWalk-Warp; each sits beside the Python that launches it and has a NumPy/torch reference.

Imports only warp, numpy and torch.
"""
