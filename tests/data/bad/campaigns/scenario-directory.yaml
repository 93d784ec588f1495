# expect: scenario-directory.yaml:2 scenario | expected a regular file
scenario: ..
runs: 10
seed: 1
