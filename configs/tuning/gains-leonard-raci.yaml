  raci:  # autopilot tune, 2026-12-16: docs/tuning.md
    x:     {Lambda0: 1, Gamma: 200, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 3, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0, Gamma_b: 0, bias_max: 0, leak: 0}
    y:     {Lambda0: 1, Gamma: 200, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 3, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0, Gamma_b: 0, bias_max: 0, leak: 0}
    z:     {Lambda0: 5.068, Gamma: 9156, sigma0: 17.73, mu: 0.01016, gamma: 0.15, lambda_min: 5.068, beta: 1.117, Lambda_max: 75.94, delta: 0.015, epsilon: 0, Gamma_b: 721.6, bias_max: 49.8, leak: 0.03482}
    roll:  {Lambda0: 1, Gamma: 20, sigma0: 10, mu: 0.01, gamma: 0.15, lambda_min: 1, beta: 1, Lambda_max: 10, delta: 0.015, epsilon: 0, Gamma_b: 13.28, bias_max: 6.64, leak: 0.2}
    pitch: {Lambda0: 1, Gamma: 20, sigma0: 10, mu: 0.01, gamma: 0.15, lambda_min: 1, beta: 1, Lambda_max: 10, delta: 0.015, epsilon: 0, Gamma_b: 14.94, bias_max: 7.47, leak: 0.2}
    yaw:   {Lambda0: 7.429, Gamma: 34.3, sigma0: 3.539, mu: 0.001735, gamma: 0.15, lambda_min: 7.429, beta: 3.103, Lambda_max: 70.56, delta: 0.015, epsilon: 0, Gamma_b: 78.84, bias_max: 9.628, leak: 0.4132}
