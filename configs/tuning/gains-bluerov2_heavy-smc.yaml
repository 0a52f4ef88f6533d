  smc:  # autopilot tune, 2026-12-16: docs/tuning.md
    x:     {K: 10, beta: 1, sigma0: 3}
    y:     {K: 10, beta: 1, sigma0: 3}
    z:     {K: 132.9, beta: 9.518, sigma0: 13.01}
    roll:  {K: 0.25, beta: 1, sigma0: 10}
    pitch: {K: 0.25, beta: 1, sigma0: 10}
    yaw:   {K: 85.53, beta: 4.014, sigma0: 0.1287}
