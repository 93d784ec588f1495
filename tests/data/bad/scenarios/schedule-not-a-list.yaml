# expect: schedule-not-a-list.yaml:3 schedule | expected a list of entries
duration_s: 30
schedule: {time_s: 5, shape: vic}
