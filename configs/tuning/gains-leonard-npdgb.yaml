  npdgb:  # autopilot tune, 2026-12-22: docs/tuning.md
    x:     {kp: 40, kd: 30, sat_p: 20, sat_d: 20}
    y:     {kp: 40, kd: 30, sat_p: 20, sat_d: 20}
    z:     {kp: 2680, kd: 796.6, sat_p: 93.81, sat_d: 89.82}
    roll:  {kp: 10, kd: 2, sat_p: 5, sat_d: 5}
    pitch: {kp: 10, kd: 2, sat_p: 5, sat_d: 5}
    yaw:   {kp: 170, kd: 59.38, sat_p: 26.42, sat_d: 15.63}
