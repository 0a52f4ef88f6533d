  smc:  # autopilot tune, 2026-12-16: docs/tuning.md
    x:     {K: 10, beta: 1, sigma0: 3}
    y:     {K: 10, beta: 1, sigma0: 3}
    z:     {K: 175.6, beta: 4.185, sigma0: 4.655}
    roll:  {K: 1, beta: 1, sigma0: 10}
    pitch: {K: 1, beta: 1, sigma0: 10}
    yaw:   {K: 94.76, beta: 3.136, sigma0: 0.6155}
