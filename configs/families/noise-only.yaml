# Diagnostic family: only the sensor noise of the standard family varies (every noise term × k,
# k from 1 to 3); everything else is the vehicle file's plant. It tells how much of a campaign's
# spread is sensor noise alone (docs/robustness.md, "What the ratio bar measures").
name: noise-only
sampler: lhs
dimensions:
  sensor_noise_scale: [1.0, 3.0]
