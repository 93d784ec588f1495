# expect: spacing-1e300.yaml:3 spacing_m | expected a number in (0, 100000]
duration_s: 30
spacing_m: 1e300
