  rac:  # autopilot tune, 2026-12-21: docs/tuning.md
    x:     {Lambda0: 1, Gamma: 100, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 1.5, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0}
    y:     {Lambda0: 1, Gamma: 100, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 1.5, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0}
    z:     {Lambda0: 6.568, Gamma: 925.7, sigma0: 6.092, mu: 0.002903, gamma: 0.15, lambda_min: 7.535, beta: 7.721, Lambda_max: 318.5, delta: 0.015, epsilon: 0}
    roll:  {Lambda0: 0.5, Gamma: 5, sigma0: 10, mu: 0.01, gamma: 0.05, lambda_min: 0.25, beta: 1, Lambda_max: 5, delta: 0.015, epsilon: 0}
    pitch: {Lambda0: 0.5, Gamma: 5, sigma0: 10, mu: 0.01, gamma: 0.05, lambda_min: 0.25, beta: 1, Lambda_max: 5, delta: 0.015, epsilon: 0}
    yaw:   {Lambda0: 31.58, Gamma: 155.2, sigma0: 0.3569, mu: 0.1012, gamma: 0.05, lambda_min: 26.77, beta: 9.964, Lambda_max: 31.58, delta: 0.015, epsilon: 0}
