  npdgb:  # autopilot tune, 2026-12-16: docs/tuning.md
    x:     {kp: 40, kd: 30, sat_p: 20, sat_d: 20}
    y:     {kp: 40, kd: 30, sat_p: 20, sat_d: 20}
    z:     {kp: 3368, kd: 807.2, sat_p: 69.02, sat_d: 121.9}
    roll:  {kp: 10, kd: 2, sat_p: 5, sat_d: 5}
    pitch: {kp: 10, kd: 2, sat_p: 5, sat_d: 5}
    yaw:   {kp: 91.97, kd: 45.82, sat_p: 21.9, sat_d: 7.829}
