  raci:  # autopilot tune, 2026-12-16: docs/tuning.md
    x:     {Lambda0: 1, Gamma: 200, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 3, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0, Gamma_b: 0, bias_max: 0, leak: 0}
    y:     {Lambda0: 1, Gamma: 200, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 3, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0, Gamma_b: 0, bias_max: 0, leak: 0}
    z:     {Lambda0: 1.183, Gamma: 31697, sigma0: 4.104, mu: 0.00581, gamma: 0.15, lambda_min: 1.183, beta: 1.002, Lambda_max: 331.3, delta: 0.015, epsilon: 0, Gamma_b: 674.8, bias_max: 49.8, leak: 0.5246}
    roll:  {Lambda0: 1, Gamma: 20, sigma0: 10, mu: 0.01, gamma: 0.15, lambda_min: 1, beta: 1, Lambda_max: 10, delta: 0.015, epsilon: 0, Gamma_b: 13.28, bias_max: 6.64, leak: 0.2}
    pitch: {Lambda0: 1, Gamma: 20, sigma0: 10, mu: 0.01, gamma: 0.15, lambda_min: 1, beta: 1, Lambda_max: 10, delta: 0.015, epsilon: 0, Gamma_b: 14.94, bias_max: 7.47, leak: 0.2}
    yaw:   {Lambda0: 8.2, Gamma: 5.923, sigma0: 9.204, mu: 0.007062, gamma: 0.15, lambda_min: 8.2, beta: 1.975, Lambda_max: 16.1, delta: 0.015, epsilon: 0, Gamma_b: 10.24, bias_max: 9.628, leak: 0.2122}
