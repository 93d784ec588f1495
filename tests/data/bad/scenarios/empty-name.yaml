# expect: empty-name.yaml:2 name | expected a name of 1 to 200 bytes, got 0
name: ""
duration_s: 30
