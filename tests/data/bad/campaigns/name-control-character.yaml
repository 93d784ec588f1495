# expect: name-control-character.yaml:2 name | without control characters
name: "a\tb"
scenario: ../../mc-scenario.yaml
runs: 10
seed: 1
