# Default airframe of the nonlinear plant (plant/quadcopter.py), SI units throughout.
#
# The first seven values are Table 1 of Shauqee, Rajendran & Suhadis (2021), copied as
# printed. The rest are ASSUMPTIONS: the paper's model needs them (eq 25/35 use J_r,
# a real rotor has speed limits and a finite spin-up time) but the paper gives none.
# Each assumption says why its value was chosen. Every key is required but the last
# (linear_drag_nspm, 0 when left out); unknown keys are refused (a typo must not
# silently fall back to a default).

# --- Table 1 ------------------------------------------------------------------------
mass_kg: 1.2                 # m
arm_length_m: 0.2            # l, rotor axis to centre of gravity
thrust_factor_b: 3.13e-5     # b (k_f), N s^2: T_i = b Omega_i^2 (eq 19)
drag_factor_d: 7.5e-7        # d (k_d), N m s^2: Q_i = d Omega_i^2 (eq 23)
ixx_kgm2: 2.353e-3           # I_x
iyy_kgm2: 2.353e-3           # I_y
izz_kgm2: 5.262e-2           # I_z. As printed: note I_z > I_x + I_y, which no real rigid
                             # body satisfies (perpendicular-axis bound); kept because the
                             # paper's model and gains were built on it.

# --- Assumptions (not in the paper) -------------------------------------------------
g_mps2: 9.81                 # standard gravity, rounded as paper_data.yaml does.

rotor_inertia_kgm2: 6.0e-5   # J_r, one rotor (propeller + motor bell) about its spin axis.
                             # The paper's b and d are those of Bouabdallah's OS4 quadrotor,
                             # whose J_r = 6e-5 kg m^2; it also matches a 10" propeller of
                             # ~13 g (thin rod, m L^2/12 = 0.013 * 0.254^2 / 12 = 7e-5)
                             # within the spread of real props. The term is zero at hover
                             # (Omega_r = 0) and small elsewhere.

omega_min_radps: 0.0         # rotors may stop: the paper's model has no idle speed, and a
                             # disarmed vehicle must be able to rest with Omega = 0.

omega_max_radps: 575.0       # Hover speed sqrt(m g / 4b) = 306.6 rad/s is 53 % of this, and
                             # thrust-to-weight = 4 b Omega_max^2 / (m g) = 3.5: typical of a
                             # 1.2 kg camera/racing-class quad (hover at 50-60 % of max speed,
                             # T/W 3-4), leaving control authority around hover.

motor_tau_s: 0.02            # first-order motor + ESC time constant, dOmega/dt =
                             # (Omega_cmd - Omega)/tau. 20 ms is typical of brushless motors
                             # driving 10" props; 20x the 1 kHz loop period, so RK4 at 1 kHz
                             # resolves it accurately.

linear_drag_nspm: 0.0        # translational drag against the air, N/(m/s): F = -k (v - w_air).
                             # 0 keeps the paper's eq 36 (no aerodynamics), so wind
                             # (plant/wind.py) has no effect until this is set; PX4's SIH
                             # uses 1.0 (SIH_KDV) for its 1 kg quad. Optional in a file.
