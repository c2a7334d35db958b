best_reward: -14.678525019800144
best_generation: 4
best_index: 6
generations_done: 5
wall_time_s: 3155.756
invocations:
- finished: true
  started_utc: '2026-12-15T12:53:57Z'
  finished_utc: '2026-12-15T13:46:33Z'
  wall_time_s: 3155.756
  executor: ProcessExecutor
  workers: 2
  cpu_count: 2
  load_average_start:
  - 15.58
  - 15.79
  - 12.12
  load_average_end:
  - 20.62
  - 18.66
  - 17.13
  evaluated: 40
  reused: 0
  generations:
  - generation: 0
    wall_time_s: 641.912
    evaluated: 8
    reused: 0
  - generation: 1
    wall_time_s: 652.8
    evaluated: 8
    reused: 0
  - generation: 2
    wall_time_s: 740.548
    evaluated: 8
    reused: 0
  - generation: 3
    wall_time_s: 548.955
    evaluated: 8
    reused: 0
  - generation: 4
    wall_time_s: 570.767
    evaluated: 8
    reused: 0
