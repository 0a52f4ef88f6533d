  npdgb:  # autopilot tune, 2026-12-22: docs/tuning.md
    x:     {kp: 20, kd: 15, sat_p: 20, sat_d: 20}
    y:     {kp: 20, kd: 15, sat_p: 20, sat_d: 20}
    z:     {kp: 14464, kd: 2400, sat_p: 92.98, sat_d: 135.1}
    roll:  {kp: 28.19, kd: 4.698, sat_p: 17.4, sat_d: 17.4}
    pitch: {kp: 15.52, kd: 2.587, sat_p: 9.58, sat_d: 9.58}
    yaw:   {kp: 85.74, kd: 139.2, sat_p: 58.31, sat_d: 11.08}
