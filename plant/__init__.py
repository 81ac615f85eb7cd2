"""Vehicle physics: the paper's linear SISO plants and the nonlinear 6-DOF quadcopter.

Pure models only: no control laws, no clocks, no messaging.
"""
