  rac:  # autopilot tune, 2026-12-21: docs/tuning.md
    x:     {Lambda0: 1, Gamma: 200, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 3, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0}
    y:     {Lambda0: 1, Gamma: 200, sigma0: 3, mu: 0.01, gamma: 0.15, lambda_min: 3, beta: 1, Lambda_max: 40, delta: 0.015, epsilon: 0}
    z:     {Lambda0: 5.526, Gamma: 11282, sigma0: 15.32, mu: 0.003255, gamma: 0.15, lambda_min: 26.06, beta: 1.768, Lambda_max: 117.3, delta: 0.015, epsilon: 0}
    roll:  {Lambda0: 0.966, Gamma: 7.959, sigma0: 11.27, mu: 0.007532, gamma: 0.15, lambda_min: 0.239, beta: 5.226, Lambda_max: 41.07, delta: 0.015, epsilon: 0}
    pitch: {Lambda0: 1.411, Gamma: 7.759, sigma0: 12.28, mu: 0.01439, gamma: 0.15, lambda_min: 2.185, beta: 2.889, Lambda_max: 16.43, delta: 0.015, epsilon: 0}
    yaw:   {Lambda0: 54.36, Gamma: 51.89, sigma0: 1.109, mu: 0.003244, gamma: 0.15, lambda_min: 18.82, beta: 3.023, Lambda_max: 58.36, delta: 0.015, epsilon: 0}
