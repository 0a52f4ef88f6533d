  pid:  # autopilot tune, 2026-12-22: docs/tuning.md
    x:     {kp: 20, ki: 1, kd: 15, i_max: 5}
    y:     {kp: 20, ki: 1, kd: 15, i_max: 5}
    z:     {kp: 13162, ki: 16621, kd: 1531, i_max: 16.3}
    roll:  {kp: 28.19, ki: 18.79, kd: 4.698, i_max: 15.45}
    pitch: {kp: 15.52, ki: 10.35, kd: 2.587, i_max: 8.507}
    yaw:   {kp: 107.6, ki: 167.7, kd: 14.98, i_max: 0.7932}
