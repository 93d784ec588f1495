# expect: generated-time-beyond-duration.yaml:6 generators.shapes.time_s | within the scenario's duration_s (30 s in run 0), got up to 45
scenario: ../../mc-scenario.yaml
runs: 10
seed: 1
generators:
  shapes: {count: [0, 1], time_s: [20, 45], names: [vic, box]}
