  smc:  # autopilot tune, 2026-12-22: docs/tuning.md
    x:     {K: 10, beta: 1, sigma0: 3}
    y:     {K: 10, beta: 1, sigma0: 3}
    z:     {K: 214.6, beta: 1.835, sigma0: 6.164}
    roll:  {K: 1, beta: 1, sigma0: 10}
    pitch: {K: 1, beta: 1, sigma0: 10}
    yaw:   {K: 106.2, beta: 3.732, sigma0: 0.4311}
