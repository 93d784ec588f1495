# expect: label-newline.yaml:4 schedule[0].shape.label | without control characters
duration_s: 30
schedule:
  - {time_s: 5, shape: {name: vic, label: "vic\nok"}}
