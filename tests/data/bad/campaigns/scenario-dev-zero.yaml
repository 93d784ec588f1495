# expect: scenario-dev-zero.yaml:2 scenario | expected a regular file
scenario: /dev/zero
runs: 10
seed: 1
