# expect: generated-entry-refused.yaml:6 generators.shapes | the scenario refuses the entry drawn at 'schedule[
scenario: ../../mc-scenario.yaml
runs: 10
seed: 1
generators:
  shapes: {count: [1, 1], time_s: [31, 45], names: [vic, box]}
