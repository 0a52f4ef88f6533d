  rac:  # autopilot tune, 2026-12-22: docs/tuning.md
    x:     {Lambda0: 1, Gamma: 100, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 1.5, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0}
    y:     {Lambda0: 1, Gamma: 100, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 1.5, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0}
    z:     {Lambda0: 5.827, Gamma: 1768, sigma0: 7.284, mu: 0.002194, gamma: 0.15, lambda_min: 3.079, beta: 9.741, Lambda_max: 215.7, delta: 0.015, epsilon: 0}
    roll:  {Lambda0: 8.7, Gamma: 5, sigma0: 0.54, mu: 0.01, gamma: 0.05, lambda_min: 8.7, beta: 6, Lambda_max: 17.4, delta: 0.015, epsilon: 0}
    pitch: {Lambda0: 4.79, Gamma: 5, sigma0: 0.54, mu: 0.01, gamma: 0.05, lambda_min: 4.79, beta: 6, Lambda_max: 9.58, delta: 0.015, epsilon: 0}
    yaw:   {Lambda0: 31.58, Gamma: 155.2, sigma0: 0.3569, mu: 0.1012, gamma: 0.05, lambda_min: 26.77, beta: 9.964, Lambda_max: 31.58, delta: 0.015, epsilon: 0}
