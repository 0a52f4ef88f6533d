  pid:  # autopilot tune, 2026-12-22: docs/tuning.md
    x:     {kp: 40, ki: 2, kd: 30, i_max: 10}
    y:     {kp: 40, ki: 2, kd: 30, i_max: 10}
    z:     {kp: 1340, ki: 685, kd: 1289, i_max: 124}
    roll:  {kp: 22.56, ki: 0.4097, kd: 1.512, i_max: 0.9103}
    pitch: {kp: 10, ki: 0.3735, kd: 2, i_max: 2}
    yaw:   {kp: 188.9, ki: 1.692, kd: 55.95, i_max: 1.992}
