# BHA between two stabilizers in a vertical well: Table 1 and Table 2 of the paper (air drilling).
# SI units, except where the key names its unit (rpm, degrees) and the collision frequency (Hz).
# The medium preset `mud` (--medium mud) sets fluid.density = 1500 and
# contact.friction_coefficient = 0.1 (paper section 3.1.2).
collar:
  youngs_modulus: 210.0e+9     # E, Pa (210 GPa)
  density: 7860.0              # rho_a, kg/m^3
  length: 21.0                 # L, m, span between the two stabilizers
  outer_diameter: 0.2286       # D_o, m (228.6 mm, 9 in)
  inner_diameter: 0.0762       # D_i, m (76.2 mm, 3 in)
  eccentricity: 0.0127         # e, m (12.7 mm), mass centre offset from geometric centre
stabilizer:
  diameter: 0.308              # D_s, m (308 mm)
borehole:
  diameter: 0.3112             # D_h, m (311.2 mm, 12 1/4 in)
operation:
  weight_on_bit: 20000.0       # P, N (20 kN), taken as the axial force in the span
  rpm: 45.0                    # Omega, rev/min
fluid:
  density: 50.0                # rho_c, kg/m^3 (compressed air)
  drag_coefficient: 1.0        # C_d, - ("damping coefficient" of Table 2)
contact:
  hertz_coefficient: 6.78e+11  # k_h, N/m^1.5
  friction_coefficient: 0.2    # mu_h, - (collar-wall Coulomb friction)
  friction_angle_deg: 0.5      # beta, degrees (stabilizer-wall friction angle, eq. 18-19)
excitation:
  collision_frequency: 1.0     # f, Hz: the stabilizer phase angle is redrawn every 1/f s (eq. 36)
model:
  restoring_law: bending       # bending (default, finite) or paper (eq. 13 literally); docs/model.md section 4
initial:                       # state at t = 0: at rest, centred
  x: 0.0                       # m
  y: 0.0                       # m
  vx: 0.0                      # m/s
  vy: 0.0                      # m/s
