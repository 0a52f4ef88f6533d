  npdgb:  # autopilot tune, 2026-12-16: docs/tuning.md
    x:     {kp: 40, kd: 30, sat_p: 20, sat_d: 20}
    y:     {kp: 40, kd: 30, sat_p: 20, sat_d: 20}
    z:     {kp: 727, kd: 212, sat_p: 97.47, sat_d: 16.04}
    roll:  {kp: 10, kd: 2, sat_p: 5, sat_d: 5}
    pitch: {kp: 10, kd: 2, sat_p: 5, sat_d: 5}
    yaw:   {kp: 69.02, kd: 11.72, sat_p: 17.55, sat_d: 3.504}
