# expect: not-yaml.yaml:3 - | not valid YAML
duration_s: 30
leader: {north_m: 0, east_m: [1, 2}
