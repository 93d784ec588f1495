# expect: runs-zero.yaml:4 runs | expected an integer in [1, 100000000]
scenario: ../../mc-scenario.yaml
seed: 1
runs: 0
