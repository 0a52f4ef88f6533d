  npdgb:  # autopilot tune, 2026-12-16: docs/tuning.md
    x:     {kp: 40, kd: 30, sat_p: 20, sat_d: 20}
    y:     {kp: 40, kd: 30, sat_p: 20, sat_d: 20}
    z:     {kp: 2372, kd: 1111, sat_p: 47.73, sat_d: 42.53}
    roll:  {kp: 10, kd: 2, sat_p: 5, sat_d: 5}
    pitch: {kp: 10, kd: 2, sat_p: 5, sat_d: 5}
    yaw:   {kp: 88.22, kd: 33.27, sat_p: 16.44, sat_d: 4.192}
