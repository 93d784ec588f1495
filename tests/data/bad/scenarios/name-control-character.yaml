# expect: name-control-character.yaml:2 name | without control characters
name: "wall\x1b[2J"
duration_s: 30
