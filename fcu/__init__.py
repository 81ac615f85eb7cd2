"""Emulated autopilot firmware: the six control laws of the paper, LQR design, gain sets, mixer."""
