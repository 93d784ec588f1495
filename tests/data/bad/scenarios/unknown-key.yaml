# expect: unknown-key.yaml:3 folowers | unknown key
duration_s: 30
folowers: 3
