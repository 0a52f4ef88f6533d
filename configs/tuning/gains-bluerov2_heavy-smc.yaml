  smc:  # autopilot tune, 2026-12-21: docs/tuning.md
    x:     {K: 10, beta: 1, sigma0: 3}
    y:     {K: 10, beta: 1, sigma0: 3}
    z:     {K: 142.5, beta: 9.039, sigma0: 10.56}
    roll:  {K: 0.25, beta: 1, sigma0: 10}
    pitch: {K: 0.25, beta: 1, sigma0: 10}
    yaw:   {K: 31.53, beta: 4.488, sigma0: 0.3722}
