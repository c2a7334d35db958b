best_reward: -2.578364719131851
best_generation: 9
best_index: 6
generations_done: 10
wall_time_s: 494.548
invocations:
- finished: true
  started_utc: '2026-12-15T13:44:26Z'
  finished_utc: '2026-12-15T13:52:41Z'
  wall_time_s: 494.548
  executor: ProcessExecutor
  workers: 2
  cpu_count: 2
  load_average_start:
  - 20.76
  - 17.58
  - 16.6
  load_average_end:
  - 11.35
  - 15.01
  - 16.18
  evaluated: 80
  reused: 0
  generations:
  - generation: 0
    wall_time_s: 74.271
    evaluated: 8
    reused: 0
  - generation: 1
    wall_time_s: 43.814
    evaluated: 8
    reused: 0
  - generation: 2
    wall_time_s: 41.183
    evaluated: 8
    reused: 0
  - generation: 3
    wall_time_s: 26.769
    evaluated: 8
    reused: 0
  - generation: 4
    wall_time_s: 27.323
    evaluated: 8
    reused: 0
  - generation: 5
    wall_time_s: 48.04
    evaluated: 8
    reused: 0
  - generation: 6
    wall_time_s: 61.977
    evaluated: 8
    reused: 0
  - generation: 7
    wall_time_s: 62.345
    evaluated: 8
    reused: 0
  - generation: 8
    wall_time_s: 53.472
    evaluated: 8
    reused: 0
  - generation: 9
    wall_time_s: 54.904
    evaluated: 8
    reused: 0
