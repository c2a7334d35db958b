best_reward: -52.15824851790018
best_generation: 8
best_index: 2
generations_done: 12
wall_time_s: 1019.678
invocations:
- finished: true
  started_utc: '2026-12-15T17:00:53Z'
  finished_utc: '2026-12-15T17:17:53Z'
  wall_time_s: 1019.678
  executor: ProcessExecutor
  workers: 2
  cpu_count: 2
  load_average_start:
  - 1.0
  - 1.18
  - 1.48
  load_average_end:
  - 1.83
  - 1.94
  - 1.82
  evaluated: 96
  reused: 0
  generations:
  - generation: 0
    wall_time_s: 57.743
    evaluated: 8
    reused: 0
  - generation: 1
    wall_time_s: 66.868
    evaluated: 8
    reused: 0
  - generation: 2
    wall_time_s: 75.259
    evaluated: 8
    reused: 0
  - generation: 3
    wall_time_s: 71.213
    evaluated: 8
    reused: 0
  - generation: 4
    wall_time_s: 79.384
    evaluated: 8
    reused: 0
  - generation: 5
    wall_time_s: 101.716
    evaluated: 8
    reused: 0
  - generation: 6
    wall_time_s: 89.8
    evaluated: 8
    reused: 0
  - generation: 7
    wall_time_s: 95.071
    evaluated: 8
    reused: 0
  - generation: 8
    wall_time_s: 93.294
    evaluated: 8
    reused: 0
  - generation: 9
    wall_time_s: 94.065
    evaluated: 8
    reused: 0
  - generation: 10
    wall_time_s: 97.907
    evaluated: 8
    reused: 0
  - generation: 11
    wall_time_s: 97.281
    evaluated: 8
    reused: 0
