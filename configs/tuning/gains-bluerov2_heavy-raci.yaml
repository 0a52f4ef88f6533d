  raci:  # autopilot tune, 2026-12-21: docs/tuning.md
    x:     {Lambda0: 1, Gamma: 100, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 1.5, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0, Gamma_b: 0, bias_max: 0, leak: 0}
    y:     {Lambda0: 1, Gamma: 100, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 1.5, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0, Gamma_b: 0, bias_max: 0, leak: 0}
    z:     {Lambda0: 87.95, Gamma: 2678, sigma0: 14.25, mu: 0.008822, gamma: 0.15, lambda_min: 87.95, beta: 5.894, Lambda_max: 141.9, delta: 0.015, epsilon: 0, Gamma_b: 707.4, bias_max: 159.6, leak: 0.5606}
    roll:  {Lambda0: 0.5, Gamma: 5, sigma0: 10, mu: 0.01, gamma: 0.05, lambda_min: 0.25, beta: 1, Lambda_max: 5, delta: 0.015, epsilon: 0, Gamma_b: 69.6, bias_max: 34.8, leak: 0.2}
    pitch: {Lambda0: 0.5, Gamma: 5, sigma0: 10, mu: 0.01, gamma: 0.05, lambda_min: 0.25, beta: 1, Lambda_max: 5, delta: 0.015, epsilon: 0, Gamma_b: 38.4, bias_max: 19.2, leak: 0.2}
    yaw:   {Lambda0: 23.47, Gamma: 67.86, sigma0: 1.284, mu: 0.001682, gamma: 0.05, lambda_min: 14.52, beta: 7.09, Lambda_max: 23.47, delta: 0.015, epsilon: 0, Gamma_b: 4.317, bias_max: 30.14, leak: 0.2908}
