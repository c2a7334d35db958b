best_reward: -17.262181473493442
best_generation: 2
best_index: 0
generations_done: 4
wall_time_s: 3457.424
invocations:
- started_utc: '2026-12-15T12:35:41Z'
  finished_utc: '2026-12-15T13:33:18Z'
  wall_time_s: 3457.424
  executor: ProcessExecutor
  workers: 2
  cpu_count: 2
  load_average_start:
  - 10.61
  - 6.58
  - 3.42
  load_average_end:
  - 13.19
  - 16.02
  - 16.71
  evaluated: 32
  reused: 0
  generations:
  - generation: 0
    wall_time_s: 773.092
    evaluated: 8
    reused: 0
  - generation: 1
    wall_time_s: 776.254
    evaluated: 8
    reused: 0
  - generation: 2
    wall_time_s: 1051.424
    evaluated: 8
    reused: 0
  - generation: 3
    wall_time_s: 856.412
    evaluated: 8
    reused: 0
