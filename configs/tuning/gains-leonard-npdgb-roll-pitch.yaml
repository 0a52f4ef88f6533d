  npdgb:  # autopilot tune, 2026-12-21: docs/tuning.md
    x:     {kp: 40, kd: 30, sat_p: 20, sat_d: 20}
    y:     {kp: 40, kd: 30, sat_p: 20, sat_d: 20}
    z:     {kp: 3368, kd: 807.2, sat_p: 69.02, sat_d: 121.9}
    roll:  {kp: 10, kd: 2, sat_p: 5, sat_d: 5}
    pitch: {kp: 10, kd: 2, sat_p: 5, sat_d: 5}
    yaw:   {kp: 158.5, kd: 42.48, sat_p: 20.9, sat_d: 12.24}
