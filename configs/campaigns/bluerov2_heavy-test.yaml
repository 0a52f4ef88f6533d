# The test family of the robustness report: seed 2, never used for tuning (which uses seed 1).
vehicle: bluerov2_heavy
family: standard
n: 200
seed: 2
scenarios: [paper-reference, S1-C1, S1-C2, S2]
controllers: [rac, raci, smc, npdgb, pid, ardusub]
seeds: [1]
