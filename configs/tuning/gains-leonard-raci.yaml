  raci:  # autopilot tune, 2026-12-16: docs/tuning.md
    x:     {Lambda0: 1, Gamma: 200, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 3, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0, Gamma_b: 0, bias_max: 0, leak: 0}
    y:     {Lambda0: 1, Gamma: 200, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 3, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0, Gamma_b: 0, bias_max: 0, leak: 0}
    z:     {Lambda0: 14.65, Gamma: 443.6, sigma0: 8.048, mu: 0.006301, gamma: 0.15, lambda_min: 14.65, beta: 0.9818, Lambda_max: 296.3, delta: 0.015, epsilon: 0, Gamma_b: 303, bias_max: 49.8, leak: 0.01398}
    roll:  {Lambda0: 1, Gamma: 20, sigma0: 10, mu: 0.01, gamma: 0.15, lambda_min: 1, beta: 1, Lambda_max: 10, delta: 0.015, epsilon: 0, Gamma_b: 13.28, bias_max: 6.64, leak: 0.2}
    pitch: {Lambda0: 1, Gamma: 20, sigma0: 10, mu: 0.01, gamma: 0.15, lambda_min: 1, beta: 1, Lambda_max: 10, delta: 0.015, epsilon: 0, Gamma_b: 14.94, bias_max: 7.47, leak: 0.2}
    yaw:   {Lambda0: 6.982, Gamma: 36.33, sigma0: 3.819, mu: 0.003446, gamma: 0.15, lambda_min: 6.982, beta: 1.895, Lambda_max: 35.82, delta: 0.015, epsilon: 0, Gamma_b: 61.84, bias_max: 9.628, leak: 0.05353}
