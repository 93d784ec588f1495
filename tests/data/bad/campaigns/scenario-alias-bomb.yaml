# expect: alias-bomb.yaml:3 - | aliases expanded
scenario: ../scenarios/alias-bomb.yaml
runs: 10
seed: 1
