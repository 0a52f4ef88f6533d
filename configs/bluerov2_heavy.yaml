# BlueROV2 Heavy (Blue Robotics), 8 x T200 thrusters, as modelled by von Benzon et al. 2022,
# "An Open-Source Benchmark Simulator: Control of a BlueROV2 Underwater Robot" (J. Mar. Sci. Eng.
# 10, 1898), Table A1; see shared/docs/plant-facts.md.
#
# PUBLISHED (von Benzon 2022, Table A1): mass, displaced volume, inertia, r_g, r_b, added mass,
# linear and quadratic damping, and the 8-thruster configuration matrix.
# PUBLISHED (Blue Robotics T200 data at 16 V): max forward 5.25 kgf, max reverse 4.07 kgf.
# ESTIMATES: water density (fresh water), T200 dead band and exponent (least-squares fit of the
# 16 V table: rms error 0.2 N), thruster lag, surface band, sensor figures (same MEMS/pressure
# class as Leonard's), and the autopilot section (RAC z and yaw tuned on the SITL; the rest are
# starting points scaled from Leonard).
#
# With rho = 1000 kg/m^3 and g = 9.81, B = rho g V = 131.45 N < W = 132.44 N: the vehicle as
# published is about 1 N heavy in fresh water, so it sinks slowly with the thrusters neutral.
name: bluerov2_heavy

thrusters:
  pwm: {min_us: 1100, max_us: 1900, neutral_us: 1500}
  curve:
    max_forward_n: 51.48    # published: T200 at 16 V, 5.25 kgf x 9.80665 (1900 us)
    max_reverse_n: 39.91    # published: T200 at 16 V, 4.07 kgf x 9.80665 (1100 us)
    deadband_us: 20         # estimate: least-squares fit of the 16 V table (19.4 us)
    exponent: 1.40          # estimate: least-squares fit of the 16 V table
  time_constant_s: 0.05     # estimate: first-order motor/propeller lag of a T200
  # Positions and directions chosen so that effectiveness_matrix() reproduces the published
  # matrix of von Benzon 2022 (rows X Y Z K M N) within 0.01: horizontal thrusters at
  # (+-0.156, +-0.111, 0.085) m at 45 deg, vertical ones at (+-0.12, +-0.218, 0) m.
  # Body frame: x forward, y starboard, z down.
  layout:
    - {name: T1 horiz fr, position_m: [ 0.156,  0.111, 0.085], direction: [ 0.70710678, -0.70710678, 0]}
    - {name: T2 horiz fl, position_m: [ 0.156, -0.111, 0.085], direction: [ 0.70710678,  0.70710678, 0]}
    - {name: T3 horiz ar, position_m: [-0.156,  0.111, 0.085], direction: [-0.70710678, -0.70710678, 0]}
    - {name: T4 horiz al, position_m: [-0.156, -0.111, 0.085], direction: [-0.70710678,  0.70710678, 0]}
    - {name: T5 vert fr,  position_m: [ 0.120,  0.218, 0.000], direction: [0, 0, -1]}
    - {name: T6 vert fl,  position_m: [ 0.120, -0.218, 0.000], direction: [0, 0,  1]}
    - {name: T7 vert ar,  position_m: [-0.120,  0.218, 0.000], direction: [0, 0,  1]}
    - {name: T8 vert al,  position_m: [-0.120, -0.218, 0.000], direction: [0, 0, -1]}

plant:
  mass_kg: 13.5                     # published
  buoyancy_n: 131.45                # published displaced volume 0.0134 m^3: B = rho g V (rho estimate)
  gravity_m_s2: 9.81
  water_density_kg_m3: 1000.0       # estimate: fresh water (pool)
  inertia_kg_m2: [0.26, 0.23, 0.37] # published (taken about the body origin, diagonal)
  r_g_m: [0.0, 0.0, 0.0]            # published
  r_b_m: [0.0, 0.0, -0.01]          # published: centre of buoyancy 1 cm above the CG
  added_mass: [6.36, 7.12, 18.68, 0.189, 0.135, 0.222]    # published (magnitudes)
  linear_damping: [13.7, 0.0, 33.0, 0.0, 0.8, 0.0]        # published (magnitudes)
  quadratic_damping: [141.0, 217.0, 190.0, 1.19, 0.47, 1.5]  # published (magnitudes)
  surface_band_m: 0.1               # estimate: buoyancy falls off over 10 cm as the hull emerges
  current_m_s: [0.0, 0.0, 0.0]
  integrator_rate_hz: 40            # RK4 steps per second: 2 per 50 ms sample (see sitl/plant.py)
  sensors:
    rate_hz: 20
    pressure:                       # estimate: MS58xx-class sensor, as on Leonard
      noise_pa: 20                  # 0.2 mbar
      resolution_pa: 10             # 0.1 mbar steps
      bias_pa: 0
      surface_pressure_pa: 101325
    imu:                            # estimate: MPU-9250-class IMU, as on Leonard
      gyro_noise_rad_s: 0.0017      # 0.1 deg/s rms
      gyro_bias_rad_s: [0.002, -0.001, 0.0015]  # estimate: residual after start-up calibration
      accel_noise_m_s2: 0.078       # 8 mg rms
      accel_bias_m_s2: [0.05, -0.04, 0.06]      # estimate: residual after calibration
      mag_noise_gauss: 0.004
      mag_field_gauss: [0.21, 0.0, 0.42]
    position: {enabled: false, rate_hz: 2, noise_m: 0.05}
    battery_v: 16.0                 # published: the T200 table's 16 V (4S battery)
    leak: false

autopilot:
  sample_rate_hz: 20
  water_density_kg_m3: 1000.0
  max_depth_m: 100.0
  position_source: false            # no USBL/DVL: x and y are not held (set true with a position sensor)
  # origin: {lat_deg: 43.6, lon_deg: 3.9}   # local frame origin, for lat/lon missions                # published: BlueROV2 standard depth rating
  controller: rac
  model:                            # what the autopilot believes (NPDGB's g(eta) compensation)
    mass_kg: 13.5
    buoyancy_n: 131.45
    r_g_m: [0.0, 0.0, 0.0]
    r_b_m: [0.0, 0.0, -0.01]
  # z and yaw: `autopilot tune` on the SITL's training family (docs/tuning.md). Roll and pitch,
  # every law: ArduSub's default attitude stiffness scaled to the axis authority A (34.8 N*m
  # roll, 19.16 N*m pitch; docs/control.md, "Roll and pitch"): with the centre of buoyancy only
  # 1 cm above the CG, weaker gains let a payload 3 cm off centre tilt it 17-67 deg, and a
  # yaw push roll it over.
  # x and y: untuned starting points (held only with a position source). tau in N / N*m, earth frame.
  rac:  # autopilot tune, 2026-12-22: docs/tuning.md
    x:     {Lambda0: 1, Gamma: 100, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 1.5, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0}
    y:     {Lambda0: 1, Gamma: 100, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 1.5, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0}
    z:     {Lambda0: 5.827, Gamma: 1768, sigma0: 7.284, mu: 0.002194, gamma: 0.15, lambda_min: 3.079, beta: 9.741, Lambda_max: 215.7, delta: 0.015, epsilon: 0}
    roll:  {Lambda0: 8.7, Gamma: 5, sigma0: 0.54, mu: 0.01, gamma: 0.05, lambda_min: 8.7, beta: 6, Lambda_max: 17.4, delta: 0.015, epsilon: 0}
    pitch: {Lambda0: 4.79, Gamma: 5, sigma0: 0.54, mu: 0.01, gamma: 0.05, lambda_min: 4.79, beta: 6, Lambda_max: 9.58, delta: 0.015, epsilon: 0}
    yaw:   {Lambda0: 31.58, Gamma: 155.2, sigma0: 0.3569, mu: 0.1012, gamma: 0.05, lambda_min: 26.77, beta: 9.964, Lambda_max: 31.58, delta: 0.015, epsilon: 0}
  raci:  # autopilot tune, 2026-12-22: docs/tuning.md
    x:     {Lambda0: 1, Gamma: 100, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 1.5, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0, Gamma_b: 0, bias_max: 0, leak: 0, sigma_fast: 0, Gamma_fast: 0}
    y:     {Lambda0: 1, Gamma: 100, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 1.5, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0, Gamma_b: 0, bias_max: 0, leak: 0, sigma_fast: 0, Gamma_fast: 0}
    z:     {Lambda0: 257.1, Gamma: 7950, sigma0: 3.267, mu: 0.006162, gamma: 0.15, lambda_min: 129.9, beta: 8.908, Lambda_max: 509.1, delta: 0.015, epsilon: 0, Gamma_b: 2192, bias_max: 159.6, leak: 0.3845, sigma_fast: 2, Gamma_fast: 79.82}
    roll:  {Lambda0: 8.7, Gamma: 5, sigma0: 0.54, mu: 0.01, gamma: 0.05, lambda_min: 8.7, beta: 6, Lambda_max: 17.4, delta: 0.015, epsilon: 0, Gamma_b: 3.132, bias_max: 34.8, leak: 0.2, sigma_fast: 0, Gamma_fast: 0}
    pitch: {Lambda0: 4.79, Gamma: 5, sigma0: 0.54, mu: 0.01, gamma: 0.05, lambda_min: 4.79, beta: 6, Lambda_max: 9.58, delta: 0.015, epsilon: 0, Gamma_b: 1.724, bias_max: 19.16, leak: 0.2, sigma_fast: 0, Gamma_fast: 0}
    yaw:   {Lambda0: 16.7, Gamma: 280.6, sigma0: 0.4282, mu: 0.001432, gamma: 0.05, lambda_min: 11.71, beta: 2.813, Lambda_max: 44.91, delta: 0.015, epsilon: 0, Gamma_b: 26.82, bias_max: 30.14, leak: 0.4304, sigma_fast: 3.25, Gamma_fast: 151.2}
  pid:  # autopilot tune, 2026-12-22: docs/tuning.md
    x:     {kp: 20, ki: 1, kd: 15, i_max: 5}
    y:     {kp: 20, ki: 1, kd: 15, i_max: 5}
    z:     {kp: 13162, ki: 16621, kd: 1531, i_max: 16.3}
    roll:  {kp: 28.19, ki: 18.79, kd: 4.698, i_max: 15.45}
    pitch: {kp: 15.52, ki: 10.35, kd: 2.587, i_max: 8.507}
    yaw:   {kp: 107.6, ki: 167.7, kd: 14.98, i_max: 0.7932}
  npdgb:  # autopilot tune, 2026-12-22: docs/tuning.md
    x:     {kp: 20, kd: 15, sat_p: 20, sat_d: 20}
    y:     {kp: 20, kd: 15, sat_p: 20, sat_d: 20}
    z:     {kp: 14464, kd: 2400, sat_p: 92.98, sat_d: 135.1}
    roll:  {kp: 28.19, kd: 4.698, sat_p: 17.4, sat_d: 17.4}
    pitch: {kp: 15.52, kd: 2.587, sat_p: 9.58, sat_d: 9.58}
    yaw:   {kp: 85.74, kd: 139.2, sat_p: 58.31, sat_d: 11.08}
  smc:  # autopilot tune, 2026-12-22: docs/tuning.md
    x:     {K: 10, beta: 1, sigma0: 3}
    y:     {K: 10, beta: 1, sigma0: 3}
    z:     {K: 142.5, beta: 9.039, sigma0: 10.56}
    roll:  {K: 17.4, beta: 6, sigma0: 0.27}
    pitch: {K: 9.58, beta: 6, sigma0: 0.27}
    yaw:   {K: 36.49, beta: 7.994, sigma0: 0.4679}
  ardusub:  # autopilot tune, 2026-12-22: docs/tuning.md
    x:     {pos_p: 1, accel_max: 1, vel_p: 1, vel_i: 0.5, vel_d: 0, vel_imax: 10, vel_flt_t_hz: 0, vel_flt_e_hz: 5, vel_flt_d_hz: 5, acc_p: 0.05, acc_i: 0, acc_d: 0, acc_imax: 0.1, acc_flt_e_hz: 20, acc_flt_d_hz: 0, authority: 112.9}
    y:     {pos_p: 1, accel_max: 1, vel_p: 1, vel_i: 0.5, vel_d: 0, vel_imax: 10, vel_flt_t_hz: 0, vel_flt_e_hz: 5, vel_flt_d_hz: 5, acc_p: 0.05, acc_i: 0, acc_d: 0, acc_imax: 0.1, acc_flt_e_hz: 20, acc_flt_d_hz: 0, authority: 112.9}
    z:     {pos_p: 7.173, accel_max: 1, vel_p: 25.88, vel_i: 0.09508, vel_d: 0, vel_imax: 10, vel_flt_t_hz: 0, vel_flt_e_hz: 5, vel_flt_d_hz: 5, acc_p: 0.5351, acc_i: 0.01127, acc_d: 0, acc_imax: 0.1, acc_flt_e_hz: 20, acc_flt_d_hz: 0, authority: 159.6}
    roll:  {pos_p: 6, accel_max: 2.094, vel_p: 0.135, vel_i: 0.09, vel_d: 0.0036, vel_imax: 0.444, vel_flt_t_hz: 30, vel_flt_e_hz: 0, vel_flt_d_hz: 30, acc_p: 0, acc_i: 0, acc_d: 0, acc_imax: 0, acc_flt_e_hz: 0, acc_flt_d_hz: 0, authority: 34.8}
    pitch: {pos_p: 6, accel_max: 2.094, vel_p: 0.135, vel_i: 0.09, vel_d: 0.0036, vel_imax: 0.444, vel_flt_t_hz: 30, vel_flt_e_hz: 0, vel_flt_d_hz: 30, acc_p: 0, acc_i: 0, acc_d: 0, acc_imax: 0, acc_flt_e_hz: 0, acc_flt_d_hz: 0, authority: 19.16}
    yaw:   {pos_p: 4.942, accel_max: 2.094, vel_p: 0.5796, vel_i: 0.3746, vel_d: 0, vel_imax: 0.222, vel_flt_t_hz: 5, vel_flt_e_hz: 0, vel_flt_d_hz: 5, acc_p: 3.984, acc_i: 0.03119, acc_d: 0, acc_imax: 0, acc_flt_e_hz: 0, acc_flt_d_hz: 0, authority: 30.14}
  trajectory:
    max_speed_m_s: 0.1
    max_accel_m_s2: 0.05
    max_yaw_rate_rad_s: 0.35
    max_yaw_accel_rad_s2: 0.35
  estimation:
    attitude_kp: 1.0
    attitude_ki: 0.02
    depth_filter_hz: 2.0
    depth_accel_hz: 0.6             # accelerometer-aided depth and ż, as on leonard
  firmware:
    link: serial:/dev/ttyACM0:115200
    watchdog_s: 0.5
  gcs:
    system_id: 1
    links: [udpout:127.0.0.1:14550]
