  raci:  # autopilot tune, 2026-12-22: docs/tuning.md
    x:     {Lambda0: 1, Gamma: 200, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 3, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0, Gamma_b: 0, bias_max: 0, leak: 0, sigma_fast: 0, Gamma_fast: 0}
    y:     {Lambda0: 1, Gamma: 200, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 3, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0, Gamma_b: 0, bias_max: 0, leak: 0, sigma_fast: 0, Gamma_fast: 0}
    z:     {Lambda0: 35.99, Gamma: 271.1, sigma0: 15.28, mu: 0.001745, gamma: 0.15, lambda_min: 1.553, beta: 1.278, Lambda_max: 237.6, delta: 0.015, epsilon: 0, Gamma_b: 1172, bias_max: 49.8, leak: 0.01487, sigma_fast: 0.6353, Gamma_fast: 6767}
    roll:  {Lambda0: 0.4172, Gamma: 25.21, sigma0: 5.762, mu: 0.00547, gamma: 0.15, lambda_min: 4.839, beta: 2.128, Lambda_max: 15.77, delta: 0.015, epsilon: 0, Gamma_b: 13.3, bias_max: 6.64, leak: 0.07304, sigma_fast: 0, Gamma_fast: 0}
    pitch: {Lambda0: 1, Gamma: 20, sigma0: 10, mu: 0.01, gamma: 0.15, lambda_min: 1, beta: 1, Lambda_max: 10, delta: 0.015, epsilon: 0, Gamma_b: 14.94, bias_max: 7.47, leak: 0.2, sigma_fast: 0, Gamma_fast: 0}
    yaw:   {Lambda0: 11.77, Gamma: 188.9, sigma0: 1.658, mu: 0.004589, gamma: 0.15, lambda_min: 5.092, beta: 2.476, Lambda_max: 48.46, delta: 0.015, epsilon: 0, Gamma_b: 46.34, bias_max: 9.628, leak: 0.09398, sigma_fast: 2, Gamma_fast: 4.814}
