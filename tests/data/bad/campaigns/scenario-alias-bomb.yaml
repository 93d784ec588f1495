# expect: alias-bomb.yaml:7 e | aliases expanded
scenario: ../scenarios/alias-bomb.yaml
runs: 10
seed: 1
