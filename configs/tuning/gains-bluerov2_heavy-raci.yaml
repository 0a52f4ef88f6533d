  raci:  # autopilot tune, 2026-12-22: docs/tuning.md
    x:     {Lambda0: 1, Gamma: 100, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 1.5, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0, Gamma_b: 0, bias_max: 0, leak: 0, sigma_fast: 0, Gamma_fast: 0}
    y:     {Lambda0: 1, Gamma: 100, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 1.5, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0, Gamma_b: 0, bias_max: 0, leak: 0, sigma_fast: 0, Gamma_fast: 0}
    z:     {Lambda0: 257.1, Gamma: 7950, sigma0: 3.267, mu: 0.006162, gamma: 0.15, lambda_min: 129.9, beta: 8.908, Lambda_max: 509.1, delta: 0.015, epsilon: 0, Gamma_b: 2192, bias_max: 159.6, leak: 0.3845, sigma_fast: 2, Gamma_fast: 79.82}
    roll:  {Lambda0: 8.7, Gamma: 5, sigma0: 0.54, mu: 0.01, gamma: 0.05, lambda_min: 8.7, beta: 6, Lambda_max: 17.4, delta: 0.015, epsilon: 0, Gamma_b: 3.132, bias_max: 34.8, leak: 0.2, sigma_fast: 0, Gamma_fast: 0}
    pitch: {Lambda0: 4.79, Gamma: 5, sigma0: 0.54, mu: 0.01, gamma: 0.05, lambda_min: 4.79, beta: 6, Lambda_max: 9.58, delta: 0.015, epsilon: 0, Gamma_b: 1.724, bias_max: 19.16, leak: 0.2, sigma_fast: 0, Gamma_fast: 0}
    yaw:   {Lambda0: 16.7, Gamma: 280.6, sigma0: 0.4282, mu: 0.001432, gamma: 0.05, lambda_min: 11.71, beta: 2.813, Lambda_max: 44.91, delta: 0.015, epsilon: 0, Gamma_b: 26.82, bias_max: 30.14, leak: 0.4304, sigma_fast: 3.25, Gamma_fast: 151.2}
