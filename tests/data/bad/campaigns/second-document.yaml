# expect: second-document.yaml:6 - | expected one YAML document
scenario: ../../mc-scenario.yaml
runs: 10
seed: 1
---
runs: 20
