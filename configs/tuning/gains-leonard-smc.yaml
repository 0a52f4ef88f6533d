  smc:  # autopilot tune, 2026-12-16: docs/tuning.md
    x:     {K: 10, beta: 1, sigma0: 3}
    y:     {K: 10, beta: 1, sigma0: 3}
    z:     {K: 296.2, beta: 3.236, sigma0: 1.292}
    roll:  {K: 1, beta: 1, sigma0: 10}
    pitch: {K: 1, beta: 1, sigma0: 10}
    yaw:   {K: 50.19, beta: 4.21, sigma0: 0.4862}
