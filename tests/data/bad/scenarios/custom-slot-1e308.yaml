# expect: custom-slot-1e308.yaml:5 initial_shape.slots[1][1] | expected a number in [-1e+07, 1e+07]
duration_s: 30
followers: 2
initial_shape:
  {name: custom, slots: [[-50, 50, 0], [-50, 1e308, 0]]}
