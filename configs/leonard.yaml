# Leonard ROV (LIRMM), the vehicle of Tijjani, Chemori & Creuze (IEEE/ASME TMECH 2020).
#
# PUBLISHED (paper, Table I): mass 28 kg, 0.75 x 0.55 x 0.45 m, floatability +9 N,
# 6 Seabotix BTD150 thrusters (2.2 kgf = 21.6 N continuous each), fully actuated,
# passively stable in roll/pitch, MS5803-14BA pressure sensor, MPU9250 IMU, 50 ms sampling,
# 100 m rated depth.
#
# ESTIMATES (not published anywhere we could find; see shared/docs/plant-facts.md):
# inertia, added mass, damping, centres of gravity/buoyancy and thruster geometry.
# - inertia: a uniform 28 kg box of 0.75 x 0.55 x 0.45 m, I = m/12 (a² + b²);
# - added mass and linear damping: BlueROV2 (Wu 2018) scaled by the mass ratio 28/11.5 = 2.43
#   for translation and by m·L² (x 6.5) for rotation; quadratic damping by the frontal-area
#   ratio (x 2.7) for translation; Zw = Yv and Mq = Nr as the paper's Appendix A found;
# - thruster layout: the BlueROV1 arrangement (two surge/yaw, three vertical, one lateral)
#   scaled to Leonard's size; the vertical thrusters' stronger (forward) side pushes up;
# - BTD150 PWM curve: the T200 shape scaled to 21.6 N forward, reverse 23 % weaker.
name: leonard

thrusters:
  pwm: {min_us: 1100, max_us: 1900, neutral_us: 1500}
  curve:
    max_forward_n: 21.6     # published: 2.2 kgf continuous
    max_reverse_n: 16.6     # estimate: reverse ~30 % weaker than forward (T200 data)
    deadband_us: 25         # estimate (T200: 1464-1536 us at 12 V)
    exponent: 1.6           # estimate: T200 curve shape
  time_constant_s: 0.1      # estimate: first-order motor lag
  layout:                   # estimate: BlueROV1 arrangement; body frame x fwd, y stbd, z down
    - {name: T1 port,      position_m: [-0.20, -0.29, 0.00], direction: [1, 0, 0]}   # outboard: ±11 N·m yaw
    - {name: T2 starboard, position_m: [-0.20,  0.29, 0.00], direction: [1, 0, 0]}
    - {name: T3 vert fl,   position_m: [ 0.15, -0.20, 0.00], direction: [0, 0, -1]}
    - {name: T4 vert fr,   position_m: [ 0.15,  0.20, 0.00], direction: [0, 0, -1]}
    - {name: T5 vert aft,  position_m: [-0.30,  0.00, 0.00], direction: [0, 0, -1]}
    - {name: T6 lateral,   position_m: [ 0.00,  0.00, 0.00], direction: [0, 1, 0]}

plant:
  mass_kg: 28.0                     # published
  buoyancy_n: 283.68                # published floatability: B - W = +9 N (W = 274.68 N)
  gravity_m_s2: 9.81
  water_density_kg_m3: 1000.0       # the paper's pool: fresh water
  inertia_kg_m2: [1.18, 1.79, 2.02] # estimate: uniform box
  r_g_m: [0.0, 0.0, 0.05]           # estimate: CG 5 cm below the centre of buoyancy
  r_b_m: [0.0, 0.0, 0.0]
  added_mass: [13.4, 30.9, 35.4, 0.78, 0.78, 0.78]         # estimate
  linear_damping: [9.8, 15.1, 15.1, 0.46, 0.46, 0.46]      # estimate (Zw = Yv, Mq = Nr)
  quadratic_damping: [49.0, 58.5, 58.5, 10.0, 10.0, 10.0]  # estimate
  surface_band_m: 0.1               # estimate: buoyancy falls off over 10 cm as the hull emerges
  current_m_s: [0.0, 0.0, 0.0]
  integrator_rate_hz: 40            # RK4 steps per second: 2 per 50 ms sample (see sitl/plant.py)
  sensors:
    rate_hz: 20                     # published: 50 ms sampling period
    pressure:                       # MS5803-14BA
      noise_pa: 20                  # 0.2 mbar high-resolution noise (~2 mm of water)
      resolution_pa: 10             # output in 0.1 mbar steps
      bias_pa: 0
      surface_pressure_pa: 101325
    imu:                            # MPU-9250
      gyro_noise_rad_s: 0.0017      # 0.1 deg/s rms
      gyro_bias_rad_s: [0.002, -0.001, 0.0015]  # estimate: residual after start-up calibration
      accel_noise_m_s2: 0.078       # 8 mg rms
      accel_bias_m_s2: [0.05, -0.04, 0.06]      # estimate: residual after calibration
      mag_noise_gauss: 0.004
      mag_field_gauss: [0.21, 0.0, 0.42]
    position: {enabled: false, rate_hz: 2, noise_m: 0.05}
    battery_v: 48.0                 # published: 48 V supply
    leak: false

autopilot:
  sample_rate_hz: 20
  water_density_kg_m3: 1000.0
  max_depth_m: 100.0
  position_source: false            # no USBL/DVL: x and y are not held (set true with a position sensor)
  # origin: {lat_deg: 43.6, lon_deg: 3.9}   # local frame origin, for lat/lon missions                # published rating
  controller: rac
  model:                            # what the autopilot believes (NPDGB's g(eta) compensation)
    mass_kg: 28.0
    buoyancy_n: 283.68
    r_g_m: [0.0, 0.0, 0.05]
    r_b_m: [0.0, 0.0, 0.0]
  # RAC gains: Table II of the paper is the starting point; tuned values and how they were
  # found are in docs/tuning.md. tau in N (x, y, z) and N*m (roll, pitch, yaw), earth frame.
  rac:  # autopilot tune, 2026-12-22: docs/tuning.md
    x:     {Lambda0: 1, Gamma: 200, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 3, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0}
    y:     {Lambda0: 1, Gamma: 200, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 3, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0}
    z:     {Lambda0: 5.526, Gamma: 11282, sigma0: 15.32, mu: 0.003255, gamma: 0.15, lambda_min: 26.06, beta: 1.768, Lambda_max: 117.3, delta: 0.015, epsilon: 0}
    roll:  {Lambda0: 0.5836, Gamma: 10.26, sigma0: 7.473, mu: 0.007025, gamma: 0.15, lambda_min: 0.3607, beta: 4.481, Lambda_max: 34.85, delta: 0.015, epsilon: 0}
    pitch: {Lambda0: 1, Gamma: 20, sigma0: 10, mu: 0.01, gamma: 0.15, lambda_min: 1, beta: 1, Lambda_max: 10, delta: 0.015, epsilon: 0}
    yaw:   {Lambda0: 54.36, Gamma: 51.89, sigma0: 1.109, mu: 0.003244, gamma: 0.15, lambda_min: 18.82, beta: 3.023, Lambda_max: 58.36, delta: 0.015, epsilon: 0}
  raci:  # autopilot tune, 2026-12-22: docs/tuning.md
    x:     {Lambda0: 1, Gamma: 200, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 3, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0, Gamma_b: 0, bias_max: 0, leak: 0, sigma_fast: 0, Gamma_fast: 0}
    y:     {Lambda0: 1, Gamma: 200, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 3, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0, Gamma_b: 0, bias_max: 0, leak: 0, sigma_fast: 0, Gamma_fast: 0}
    z:     {Lambda0: 35.99, Gamma: 271.1, sigma0: 15.28, mu: 0.001745, gamma: 0.15, lambda_min: 1.553, beta: 1.278, Lambda_max: 237.6, delta: 0.015, epsilon: 0, Gamma_b: 1172, bias_max: 49.8, leak: 0.01487, sigma_fast: 0.6353, Gamma_fast: 6767}
    roll:  {Lambda0: 0.4172, Gamma: 25.21, sigma0: 5.762, mu: 0.00547, gamma: 0.15, lambda_min: 4.839, beta: 2.128, Lambda_max: 15.77, delta: 0.015, epsilon: 0, Gamma_b: 13.3, bias_max: 6.64, leak: 0.07304, sigma_fast: 0, Gamma_fast: 0}
    pitch: {Lambda0: 1, Gamma: 20, sigma0: 10, mu: 0.01, gamma: 0.15, lambda_min: 1, beta: 1, Lambda_max: 10, delta: 0.015, epsilon: 0, Gamma_b: 14.94, bias_max: 7.47, leak: 0.2, sigma_fast: 0, Gamma_fast: 0}
    yaw:   {Lambda0: 11.77, Gamma: 188.9, sigma0: 1.658, mu: 0.004589, gamma: 0.15, lambda_min: 5.092, beta: 2.476, Lambda_max: 48.46, delta: 0.015, epsilon: 0, Gamma_b: 46.34, bias_max: 9.628, leak: 0.09398, sigma_fast: 2, Gamma_fast: 4.814}
  pid:  # autopilot tune, 2026-12-22: docs/tuning.md
    x:     {kp: 40, ki: 2, kd: 30, i_max: 10}
    y:     {kp: 40, ki: 2, kd: 30, i_max: 10}
    z:     {kp: 1340, ki: 685, kd: 1289, i_max: 124}
    roll:  {kp: 22.56, ki: 0.4097, kd: 1.512, i_max: 0.9103}
    pitch: {kp: 10, ki: 0.3735, kd: 2, i_max: 2}
    yaw:   {kp: 188.9, ki: 1.692, kd: 55.95, i_max: 1.992}
  npdgb:  # autopilot tune, 2026-12-22: docs/tuning.md
    x:     {kp: 40, kd: 30, sat_p: 20, sat_d: 20}
    y:     {kp: 40, kd: 30, sat_p: 20, sat_d: 20}
    z:     {kp: 2680, kd: 796.6, sat_p: 93.81, sat_d: 89.82}
    roll:  {kp: 10, kd: 2, sat_p: 5, sat_d: 5}
    pitch: {kp: 10, kd: 2, sat_p: 5, sat_d: 5}
    yaw:   {kp: 170, kd: 59.38, sat_p: 26.42, sat_d: 15.63}
  smc:  # autopilot tune, 2026-12-22: docs/tuning.md
    x:     {K: 10, beta: 1, sigma0: 3}
    y:     {K: 10, beta: 1, sigma0: 3}
    z:     {K: 214.6, beta: 1.835, sigma0: 6.164}
    roll:  {K: 1, beta: 1, sigma0: 10}
    pitch: {K: 1, beta: 1, sigma0: 10}
    yaw:   {K: 106.2, beta: 3.732, sigma0: 0.4311}
  ardusub:  # autopilot tune, 2026-12-22: docs/tuning.md
    x:     {pos_p: 1, accel_max: 1, vel_p: 1, vel_i: 0.5, vel_d: 0, vel_imax: 10, vel_flt_t_hz: 0, vel_flt_e_hz: 5, vel_flt_d_hz: 5, acc_p: 0.05, acc_i: 0, acc_d: 0, acc_imax: 0.1, acc_flt_e_hz: 20, acc_flt_d_hz: 0, authority: 33.2}
    y:     {pos_p: 1, accel_max: 1, vel_p: 1, vel_i: 0.5, vel_d: 0, vel_imax: 10, vel_flt_t_hz: 0, vel_flt_e_hz: 5, vel_flt_d_hz: 5, acc_p: 0.05, acc_i: 0, acc_d: 0, acc_imax: 0.1, acc_flt_e_hz: 20, acc_flt_d_hz: 0, authority: 16.6}
    z:     {pos_p: 1.228, accel_max: 1, vel_p: 6.94, vel_i: 5, vel_d: 0, vel_imax: 10, vel_flt_t_hz: 0, vel_flt_e_hz: 5, vel_flt_d_hz: 5, acc_p: 2.522, acc_i: 0.2629, acc_d: 0, acc_imax: 0.1, acc_flt_e_hz: 20, acc_flt_d_hz: 0, authority: 49.8}
    roll:  {pos_p: 9.72, accel_max: 2.094, vel_p: 0.9923, vel_i: 0.6788, vel_d: 0.005843, vel_imax: 0.444, vel_flt_t_hz: 30, vel_flt_e_hz: 0, vel_flt_d_hz: 30, acc_p: 0, acc_i: 0, acc_d: 0, acc_imax: 0, acc_flt_e_hz: 0, acc_flt_d_hz: 0, authority: 6.64}
    pitch: {pos_p: 6, accel_max: 2.094, vel_p: 0.135, vel_i: 0.09, vel_d: 0.0036, vel_imax: 0.444, vel_flt_t_hz: 30, vel_flt_e_hz: 0, vel_flt_d_hz: 30, acc_p: 0, acc_i: 0, acc_d: 0, acc_imax: 0, acc_flt_e_hz: 0, acc_flt_d_hz: 0, authority: 7.47}
    yaw:   {pos_p: 3.046, accel_max: 2.094, vel_p: 6.741, vel_i: 0.02892, vel_d: 0, vel_imax: 0.222, vel_flt_t_hz: 5, vel_flt_e_hz: 0, vel_flt_d_hz: 5, acc_p: 0.1552, acc_i: 0.02664, acc_d: 0, acc_imax: 0, acc_flt_e_hz: 0, acc_flt_d_hz: 0, authority: 9.628}
  trajectory:
    max_speed_m_s: 0.1
    max_accel_m_s2: 0.05
    max_yaw_rate_rad_s: 0.35
    max_yaw_accel_rad_s2: 0.35
  estimation:
    attitude_kp: 1.0
    attitude_ki: 0.02
    depth_filter_hz: 2.0            # pressure-only differentiation (used when depth_accel_hz is 0)
    depth_accel_hz: 0.6             # depth and ż from pressure aided by the accelerometer (docs/tuning.md)
  firmware:
    link: serial:/dev/ttyACM0:115200
    watchdog_s: 0.5
  gcs:
    system_id: 1
    links: [udpout:127.0.0.1:14550]
