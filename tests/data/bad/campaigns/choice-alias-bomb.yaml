# expect: choice-alias-bomb.yaml:5 dispersions | aliases expanded
scenario: ../../mc-scenario.yaml
runs: 10
seed: 1
dispersions:
  - path: schedule[0].shape
    dist: choice
    values:
      - &a [vic, vic, vic, vic, vic, vic, vic, vic, vic, vic]
      - &b [*a, *a, *a, *a, *a, *a, *a, *a, *a, *a]
      - &c [*b, *b, *b, *b, *b, *b, *b, *b, *b, *b]
      - &d [*c, *c, *c, *c, *c, *c, *c, *c, *c, *c]
      - &e [*d, *d, *d, *d, *d, *d, *d, *d, *d, *d]
      - &f [*e, *e, *e, *e, *e, *e, *e, *e, *e, *e]
      - &g [*f, *f, *f, *f, *f, *f, *f, *f, *f, *f]
      - &h [*g, *g, *g, *g, *g, *g, *g, *g, *g, *g]
