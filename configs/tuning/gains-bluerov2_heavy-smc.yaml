  smc:  # autopilot tune, 2026-12-22: docs/tuning.md
    x:     {K: 10, beta: 1, sigma0: 3}
    y:     {K: 10, beta: 1, sigma0: 3}
    z:     {K: 142.5, beta: 9.039, sigma0: 10.56}
    roll:  {K: 17.4, beta: 6, sigma0: 0.27}
    pitch: {K: 9.58, beta: 6, sigma0: 0.27}
    yaw:   {K: 36.49, beta: 7.994, sigma0: 0.4679}
