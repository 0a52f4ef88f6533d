  raci:  # autopilot tune, 2026-12-16: docs/tuning.md
    x:     {Lambda0: 1, Gamma: 100, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 1.5, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0, Gamma_b: 0, bias_max: 0, leak: 0}
    y:     {Lambda0: 1, Gamma: 100, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 1.5, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0, Gamma_b: 0, bias_max: 0, leak: 0}
    z:     {Lambda0: 26.64, Gamma: 34982, sigma0: 2.39, mu: 0.04031, gamma: 0.15, lambda_min: 26.64, beta: 6.006, Lambda_max: 950.1, delta: 0.015, epsilon: 0, Gamma_b: 63.98, bias_max: 159.6, leak: 0.04993}
    roll:  {Lambda0: 0.5, Gamma: 5, sigma0: 10, mu: 0.01, gamma: 0.05, lambda_min: 0.25, beta: 1, Lambda_max: 5, delta: 0.015, epsilon: 0, Gamma_b: 69.6, bias_max: 34.8, leak: 0.2}
    pitch: {Lambda0: 0.5, Gamma: 5, sigma0: 10, mu: 0.01, gamma: 0.05, lambda_min: 0.25, beta: 1, Lambda_max: 5, delta: 0.015, epsilon: 0, Gamma_b: 38.4, bias_max: 19.2, leak: 0.2}
    yaw:   {Lambda0: 6.518, Gamma: 18.47, sigma0: 0.8052, mu: 0.002835, gamma: 0.05, lambda_min: 6.518, beta: 1.004, Lambda_max: 8.894, delta: 0.015, epsilon: 0, Gamma_b: 17.27, bias_max: 30.14, leak: 0.006099}
