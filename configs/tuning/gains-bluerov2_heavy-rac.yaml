  rac:  # autopilot tune, 2026-12-16: docs/tuning.md
    x:     {Lambda0: 1, Gamma: 100, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 1.5, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0}
    y:     {Lambda0: 1, Gamma: 100, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 1.5, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0}
    z:     {Lambda0: 2.703, Gamma: 1891, sigma0: 14.77, mu: 0.0053, gamma: 0.15, lambda_min: 2.703, beta: 9.435, Lambda_max: 127.9, delta: 0.015, epsilon: 0}
    roll:  {Lambda0: 0.5, Gamma: 5, sigma0: 10, mu: 0.01, gamma: 0.05, lambda_min: 0.25, beta: 1, Lambda_max: 5, delta: 0.015, epsilon: 0}
    pitch: {Lambda0: 0.5, Gamma: 5, sigma0: 10, mu: 0.01, gamma: 0.05, lambda_min: 0.25, beta: 1, Lambda_max: 5, delta: 0.015, epsilon: 0}
    yaw:   {Lambda0: 16.49, Gamma: 57.3, sigma0: 0.2373, mu: 0.05722, gamma: 0.05, lambda_min: 16.49, beta: 9.651, Lambda_max: 39.89, delta: 0.015, epsilon: 0}
