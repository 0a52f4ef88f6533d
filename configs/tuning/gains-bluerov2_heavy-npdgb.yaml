  npdgb:  # autopilot tune, 2026-12-21: docs/tuning.md
    x:     {kp: 20, kd: 15, sat_p: 20, sat_d: 20}
    y:     {kp: 20, kd: 15, sat_p: 20, sat_d: 20}
    z:     {kp: 14464, kd: 2400, sat_p: 92.98, sat_d: 135.1}
    roll:  {kp: 2.5, kd: 0.5, sat_p: 2, sat_d: 2}
    pitch: {kp: 2.5, kd: 0.5, sat_p: 2, sat_d: 2}
    yaw:   {kp: 46.5, kd: 4.997, sat_p: 66.1, sat_d: 17.05}
