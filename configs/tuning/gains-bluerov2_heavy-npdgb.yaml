  npdgb:  # autopilot tune, 2026-12-16: docs/tuning.md
    x:     {kp: 20, kd: 15, sat_p: 20, sat_d: 20}
    y:     {kp: 20, kd: 15, sat_p: 20, sat_d: 20}
    z:     {kp: 3536, kd: 3664, sat_p: 94.17, sat_d: 74.3}
    roll:  {kp: 2.5, kd: 0.5, sat_p: 2, sat_d: 2}
    pitch: {kp: 2.5, kd: 0.5, sat_p: 2, sat_d: 2}
    yaw:   {kp: 74.59, kd: 4.791, sat_p: 7.308, sat_d: 2.586}
