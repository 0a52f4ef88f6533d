  pid:  # autopilot tune, 2026-12-16: docs/tuning.md
    x:     {kp: 40, ki: 2, kd: 30, i_max: 10}
    y:     {kp: 40, ki: 2, kd: 30, i_max: 10}
    z:     {kp: 1340, ki: 685, kd: 1289, i_max: 124}
    roll:  {kp: 10, ki: 0, kd: 2, i_max: 2}
    pitch: {kp: 10, ki: 0, kd: 2, i_max: 2}
    yaw:   {kp: 180.2, ki: 1.507, kd: 50, i_max: 1.182}
