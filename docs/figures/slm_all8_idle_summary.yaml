best_reward: -17.252242739864737
best_generation: 0
best_index: 4
generations_done: 4
wall_time_s: 238.767
invocations:
- finished: true
  started_utc: '2026-12-15T14:48:59Z'
  finished_utc: '2026-12-15T14:52:57Z'
  wall_time_s: 238.767
  executor: ProcessExecutor
  workers: 2
  cpu_count: 2
  load_average_start:
  - 0.62
  - 0.94
  - 2.51
  load_average_end:
  - 1.9
  - 1.49
  - 2.36
  evaluated: 32
  reused: 0
  generations:
  - generation: 0
    wall_time_s: 56.076
    evaluated: 8
    reused: 0
  - generation: 1
    wall_time_s: 58.372
    evaluated: 8
    reused: 0
  - generation: 2
    wall_time_s: 62.299
    evaluated: 8
    reused: 0
  - generation: 3
    wall_time_s: 61.995
    evaluated: 8
    reused: 0
