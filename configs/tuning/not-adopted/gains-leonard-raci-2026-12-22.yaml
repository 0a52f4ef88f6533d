  raci:  # autopilot tune, 2026-12-22: docs/tuning.md
    x:     {Lambda0: 1, Gamma: 200, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 3, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0, Gamma_b: 0, bias_max: 0, leak: 0, sigma_fast: 0, Gamma_fast: 0}
    y:     {Lambda0: 1, Gamma: 200, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 3, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0, Gamma_b: 0, bias_max: 0, leak: 0, sigma_fast: 0, Gamma_fast: 0}
    z:     {Lambda0: 108.1, Gamma: 30.51, sigma0: 9.748, mu: 0.008352, gamma: 0.15, lambda_min: 0.9099, beta: 1.226, Lambda_max: 350.1, delta: 0.015, epsilon: 0, Gamma_b: 257.5, bias_max: 49.8, leak: 0.01508, sigma_fast: 0.455, Gamma_fast: 2803}
    roll:  {Lambda0: 0.4172, Gamma: 25.21, sigma0: 5.762, mu: 0.00547, gamma: 0.15, lambda_min: 4.839, beta: 2.128, Lambda_max: 15.77, delta: 0.015, epsilon: 0, Gamma_b: 13.3, bias_max: 6.64, leak: 0.07304, sigma_fast: 0, Gamma_fast: 0}
    pitch: {Lambda0: 1, Gamma: 20, sigma0: 10, mu: 0.01, gamma: 0.15, lambda_min: 1, beta: 1, Lambda_max: 10, delta: 0.015, epsilon: 0, Gamma_b: 14.94, bias_max: 7.47, leak: 0.2, sigma_fast: 0, Gamma_fast: 0}
    yaw:   {Lambda0: 42.65, Gamma: 138, sigma0: 1.393, mu: 0.001726, gamma: 0.15, lambda_min: 3.888, beta: 2.482, Lambda_max: 42.65, delta: 0.015, epsilon: 0, Gamma_b: 55.06, bias_max: 9.628, leak: 0.06184, sigma_fast: 0.009203, Gamma_fast: 40.28}
