# Diagnostic: the sensor-noise dimension of the standard family alone (seed 2, as the test family).
vehicle: leonard
family: noise-only
n: 50
seed: 2
scenarios: [paper-reference, S1-C1, S2]
controllers: [rac, raci, smc, npdgb, pid, ardusub]
seeds: [1]
