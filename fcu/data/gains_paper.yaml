# Gain set "paper": the gains of Tables 2-7 of Shauqee et al. (2021) exactly as printed.
#
# LQR gains K are not stored: the firmware computes them from Q and R with control.lqr
# on the plant realisation (Table 4 is reproduced to 4 decimals; tests/fcu/test_design.py).
# P-LQR, PD-LQR and PD2-LQR inherit Q_diag and R from the LQR entry of the same axis.
#
# deriv_filter_radps is NOT in the paper: it is the bandwidth N of the first-order
# derivative filter N s/(s+N) that stands in for the numerical lag of Simulink's du/dt
# block. The PD and PID values are fitted so that the 1 kHz loop reproduces the rows of
# Tables 8-11 (docs/reproduction.md); PD-LQR and PD2-LQR have no reproducible row to
# fit, so they use 1000 rad/s (about 160 Hz, below the 500 Hz Nyquist rate of 1 kHz).
# tests/fcu/test_gains.py checks every gain below against paper_data.yaml.
name: paper
plant: paper
prefilter: false
laws:
  PID:
    roll: {Kp: 4.6094, Ki: 4.0755, Kd: 0.5097, deriv_filter_radps: 300}
    pitch: {Kp: 13.9934, Ki: 7.3931, Kd: 1.7023, deriv_filter_radps: 300}
    yaw: {Kp: 100, Ki: 1, Kd: 1, deriv_filter_radps: 250}
    z: {Kp: 98.9629, Ki: 1.7538e-15, Kd: 12.6053, deriv_filter_radps: 55}
  PD:
    roll: {Kp: 73.4042, Kd: 8.1973, deriv_filter_radps: 1000}
    pitch: {Kp: 102.8174, Kd: 10.6424, deriv_filter_radps: 1000}
    yaw: {Kp: 30.8183, Kd: 0.082, deriv_filter_radps: 300}
    z: {Kp: 27.8877, Kd: 3.1904, deriv_filter_radps: 60}
  LQR:
    roll: {Q_diag: [3.8, 32.14, 0.922], R: 1}
    pitch: {Q_diag: [3.8, 32.14, 0.922], R: 1}
    yaw: {Q_diag: [3.8, 32.14], R: 1}
    z: {Q_diag: [3.8, 32.14], R: 1}
  P-LQR:
    roll: {Kp: 0.4058}
    pitch: {Kp: 0.0029}
    yaw: {Kp: 0.989}
    z: {Kp: 0.8305}
  PD-LQR:
    roll: {Kp: 0.8809, Kd: 0.1047, deriv_filter_radps: 1000}
    pitch: {Kp: 0.968, Kd: 0.1238, deriv_filter_radps: 1000}
    yaw: {Kp: 0.9907, Kd: 0.1, deriv_filter_radps: 1000}
    z: {Kp: 0.9348, Kd: 0.1188, deriv_filter_radps: 1000}
  PD2-LQR:
    roll: {Kp: 0.978, Kd1: 0.0069, Kd2: 0.0335, deriv_filter_radps: 1000}
    pitch: {Kp: 0.9012, Kd1: 0.0548, Kd2: 0.00066312, deriv_filter_radps: 1000}
    yaw: {Kp: 0.9996, Kd1: 6.0278e-05, Kd2: 0.001, deriv_filter_radps: 1000}
    z: {Kp: 0.9977, Kd1: 0.0223, Kd2: 0.0058, deriv_filter_radps: 1000}
