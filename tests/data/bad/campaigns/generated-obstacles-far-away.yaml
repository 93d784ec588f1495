# expect: generated-obstacles-far-away.yaml:6 generators.obstacles.north_m[1] | expected a number in [-1e+07, 1e+07]
scenario: ../../mc-scenario.yaml
runs: 10
seed: 1
generators:
  obstacles: {count: [1, 2], north_m: [0, 1e300], east_m: [-100, 100]}
