  rac:  # autopilot tune, 2026-12-16: docs/tuning.md
    x:     {Lambda0: 1, Gamma: 200, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 3, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0}
    y:     {Lambda0: 1, Gamma: 200, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 3, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0}
    z:     {Lambda0: 3.504, Gamma: 1601, sigma0: 8.082, mu: 0.01794, gamma: 0.15, lambda_min: 3.504, beta: 2.055, Lambda_max: 124.6, delta: 0.015, epsilon: 0}
    roll:  {Lambda0: 1, Gamma: 20, sigma0: 10, mu: 0.01, gamma: 0.15, lambda_min: 1, beta: 1, Lambda_max: 10, delta: 0.015, epsilon: 0}
    pitch: {Lambda0: 1, Gamma: 20, sigma0: 10, mu: 0.01, gamma: 0.15, lambda_min: 1, beta: 1, Lambda_max: 10, delta: 0.015, epsilon: 0}
    yaw:   {Lambda0: 8.201, Gamma: 98.74, sigma0: 3.296, mu: 0.002291, gamma: 0.15, lambda_min: 8.201, beta: 2.119, Lambda_max: 14.08, delta: 0.015, epsilon: 0}
