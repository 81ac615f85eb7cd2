"""Emulated autopilot firmware: the six control laws of the paper, LQR design, gain sets, mixer."""

# Importing plant first pins the BLAS thread pools to one thread before any fcu module
# imports NumPy (see plant/__init__.py): a spinning BLAS worker thread, started by an
# LQR design, otherwise competes with the loop for a core.
import plant as _plant  # noqa: F401
