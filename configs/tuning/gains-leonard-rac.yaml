  rac:  # autopilot tune, 2026-12-16: docs/tuning.md
    x:     {Lambda0: 1, Gamma: 200, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 3, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0}
    y:     {Lambda0: 1, Gamma: 200, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 3, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0}
    z:     {Lambda0: 6.148, Gamma: 10651, sigma0: 16.44, mu: 0.003103, gamma: 0.15, lambda_min: 6.148, beta: 1.534, Lambda_max: 111.8, delta: 0.015, epsilon: 0}
    roll:  {Lambda0: 1, Gamma: 20, sigma0: 10, mu: 0.01, gamma: 0.15, lambda_min: 1, beta: 1, Lambda_max: 10, delta: 0.015, epsilon: 0}
    pitch: {Lambda0: 1, Gamma: 20, sigma0: 10, mu: 0.01, gamma: 0.15, lambda_min: 1, beta: 1, Lambda_max: 10, delta: 0.015, epsilon: 0}
    yaw:   {Lambda0: 24.03, Gamma: 42.71, sigma0: 3.669, mu: 0.001751, gamma: 0.15, lambda_min: 24.03, beta: 3.06, Lambda_max: 24.03, delta: 0.015, epsilon: 0}
