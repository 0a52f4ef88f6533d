  smc:  # autopilot tune, 2026-12-16: docs/tuning.md
    x:     {K: 10, beta: 1, sigma0: 3}
    y:     {K: 10, beta: 1, sigma0: 3}
    z:     {K: 96.05, beta: 8.245, sigma0: 15.44}
    roll:  {K: 0.25, beta: 1, sigma0: 10}
    pitch: {K: 0.25, beta: 1, sigma0: 10}
    yaw:   {K: 7.474, beta: 3.278, sigma0: 11.53}
