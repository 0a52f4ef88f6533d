  rac:  # autopilot tune, 2026-12-22: docs/tuning.md
    x:     {Lambda0: 1, Gamma: 200, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 3, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0}
    y:     {Lambda0: 1, Gamma: 200, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 3, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0}
    z:     {Lambda0: 5.526, Gamma: 11282, sigma0: 15.32, mu: 0.003255, gamma: 0.15, lambda_min: 26.06, beta: 1.768, Lambda_max: 117.3, delta: 0.015, epsilon: 0}
    roll:  {Lambda0: 0.5836, Gamma: 10.26, sigma0: 7.473, mu: 0.007025, gamma: 0.15, lambda_min: 0.3607, beta: 4.481, Lambda_max: 34.85, delta: 0.015, epsilon: 0}
    pitch: {Lambda0: 1, Gamma: 20, sigma0: 10, mu: 0.01, gamma: 0.15, lambda_min: 1, beta: 1, Lambda_max: 10, delta: 0.015, epsilon: 0}
    yaw:   {Lambda0: 54.36, Gamma: 51.89, sigma0: 1.109, mu: 0.003244, gamma: 0.15, lambda_min: 18.82, beta: 3.023, Lambda_max: 58.36, delta: 0.015, epsilon: 0}
