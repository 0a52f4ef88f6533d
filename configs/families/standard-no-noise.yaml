# Diagnostic family: the standard family without its sensor-noise dimension (noise as in the
# vehicle file). With configs/families/noise-only.yaml it splits a campaign's spread into what
# the plant's dynamics and what its sensors do (docs/robustness.md, "What the ratio bar measures").
name: standard-no-noise
sampler: lhs
dimensions:
  mass_scale: [0.7, 1.3]                                  # a payload: ±30 %
  inertia_scale: [0.7, 1.3]
  added_mass_scale: {range: [0.5, 2.0], log: true}
  linear_damping_scale: {range: [0.5, 2.0], log: true}
  quadratic_damping_scale: {range: [0.5, 2.0], log: true}
  floatability_scale: [0.0, 4.0]                          # B − W from 0 to 4× nominal
  cg_x_m: [-0.03, 0.03]
  cg_y_m: [-0.03, 0.03]
  cg_z_m: [-0.02, 0.02]
  thruster_efficiency: [0.7, 1.0]                         # each thruster on its own
  deadband_scale: [1.0, 2.0]
  time_constant_scale: {range: [0.5, 2.0], log: true}
  current_speed_m_s: [0.0, 0.2]                           # any horizontal direction
