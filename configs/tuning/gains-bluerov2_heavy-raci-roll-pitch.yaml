  raci:  # autopilot tune, 2026-12-21: docs/tuning.md
    x:     {Lambda0: 1, Gamma: 100, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 1.5, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0, Gamma_b: 0, bias_max: 0, leak: 0}
    y:     {Lambda0: 1, Gamma: 100, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 1.5, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0, Gamma_b: 0, bias_max: 0, leak: 0}
    z:     {Lambda0: 257.1, Gamma: 7950, sigma0: 3.267, mu: 0.006162, gamma: 0.15, lambda_min: 129.9, beta: 8.908, Lambda_max: 509.1, delta: 0.015, epsilon: 0, Gamma_b: 2192, bias_max: 159.6, leak: 0.3845}
    roll:  {Lambda0: 8.7, Gamma: 5, sigma0: 0.54, mu: 0.01, gamma: 0.05, lambda_min: 8.7, beta: 6, Lambda_max: 17.4, delta: 0.015, epsilon: 0, Gamma_b: 3.132, bias_max: 34.8, leak: 0.2}
    pitch: {Lambda0: 4.79, Gamma: 5, sigma0: 0.54, mu: 0.01, gamma: 0.05, lambda_min: 4.79, beta: 6, Lambda_max: 9.58, delta: 0.015, epsilon: 0, Gamma_b: 1.724, bias_max: 19.16, leak: 0.2}
    yaw:   {Lambda0: 25.99, Gamma: 257.2, sigma0: 0.7998, mu: 0.008505, gamma: 0.05, lambda_min: 20.42, beta: 3.938, Lambda_max: 25.99, delta: 0.015, epsilon: 0, Gamma_b: 41.27, bias_max: 30.14, leak: 0.1554}
