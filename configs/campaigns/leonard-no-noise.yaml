# Diagnostic: the standard family without its sensor-noise dimension (200 plants, seed 2).
vehicle: leonard
family: standard-no-noise
n: 200
seed: 2
scenarios: [paper-reference, S1-C1]
controllers: [rac, raci, pid, ardusub]
seeds: [1]
