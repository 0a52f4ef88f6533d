  smc:  # autopilot tune, 2026-12-21: docs/tuning.md
    x:     {K: 10, beta: 1, sigma0: 3}
    y:     {K: 10, beta: 1, sigma0: 3}
    z:     {K: 214.6, beta: 1.835, sigma0: 6.164}
    roll:  {K: 7.608, beta: 3.606, sigma0: 6.255}
    pitch: {K: 12.4, beta: 3.06, sigma0: 6.539}
    yaw:   {K: 106.2, beta: 3.732, sigma0: 0.4311}
