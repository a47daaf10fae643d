"""Warp kernels of pchands_warp, one module per family (installed as ``pchands_warp.kernels``)."""
