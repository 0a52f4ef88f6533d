  pid:  # autopilot tune, 2026-12-21: docs/tuning.md
    x:     {kp: 40, ki: 2, kd: 30, i_max: 10}
    y:     {kp: 40, ki: 2, kd: 30, i_max: 10}
    z:     {kp: 1340, ki: 685, kd: 1289, i_max: 124}
    roll:  {kp: 61.96, ki: 86.25, kd: 18.48, i_max: 8.068}
    pitch: {kp: 115.6, ki: 296.4, kd: 29.77, i_max: 1.072}
    yaw:   {kp: 188.9, ki: 1.692, kd: 55.95, i_max: 1.992}
