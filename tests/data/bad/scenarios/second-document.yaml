# expect: second-document.yaml:5 - | expected one YAML document
duration_s: 30
followers: 2
---
duration_s: 60
