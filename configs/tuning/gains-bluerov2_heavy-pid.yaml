  pid:  # autopilot tune, 2026-12-21: docs/tuning.md
    x:     {kp: 20, ki: 1, kd: 15, i_max: 5}
    y:     {kp: 20, ki: 1, kd: 15, i_max: 5}
    z:     {kp: 13162, ki: 16621, kd: 1531, i_max: 16.3}
    roll:  {kp: 2.5, ki: 0, kd: 0.5, i_max: 0.5}
    pitch: {kp: 2.5, ki: 0, kd: 0.5, i_max: 0.5}
    yaw:   {kp: 41.53, ki: 3.527, kd: 12.42, i_max: 2.96}
