  rac:  # autopilot tune, 2026-12-16: docs/tuning.md
    x:     {Lambda0: 1, Gamma: 100, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 1.5, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0}
    y:     {Lambda0: 1, Gamma: 100, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 1.5, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0}
    z:     {Lambda0: 1.705, Gamma: 377.2, sigma0: 10.92, mu: 0.001355, gamma: 0.15, lambda_min: 1.705, beta: 0.8564, Lambda_max: 170.1, delta: 0.015, epsilon: 0}
    roll:  {Lambda0: 0.5, Gamma: 5, sigma0: 10, mu: 0.01, gamma: 0.05, lambda_min: 0.25, beta: 1, Lambda_max: 5, delta: 0.015, epsilon: 0}
    pitch: {Lambda0: 0.5, Gamma: 5, sigma0: 10, mu: 0.01, gamma: 0.05, lambda_min: 0.25, beta: 1, Lambda_max: 5, delta: 0.015, epsilon: 0}
    yaw:   {Lambda0: 10.41, Gamma: 8651, sigma0: 0.4359, mu: 0.1261, gamma: 0.05, lambda_min: 10.41, beta: 1.473, Lambda_max: 33.25, delta: 0.015, epsilon: 0}
