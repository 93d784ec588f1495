# expect: duplicate-key.yaml:3 duration_s | duplicate key
duration_s: 30
duration_s: 60
