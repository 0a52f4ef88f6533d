  pid:  # autopilot tune, 2026-12-16: docs/tuning.md
    x:     {kp: 40, ki: 2, kd: 30, i_max: 10}
    y:     {kp: 40, ki: 2, kd: 30, i_max: 10}
    z:     {kp: 1103, ki: 1807, kd: 486.4, i_max: 12.25}
    roll:  {kp: 10, ki: 0, kd: 2, i_max: 2}
    pitch: {kp: 10, ki: 0, kd: 2, i_max: 2}
    yaw:   {kp: 136.7, ki: 5.353, kd: 41.77, i_max: 1.82}
