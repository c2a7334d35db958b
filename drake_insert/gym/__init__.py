"""Gymnasium environments of drake_insert (docs/GYM.md); importing this registers them:
`drake_insert/Attempt-v0` (the geometric task simulator, fast), `drake_insert/Insert-v0`
(the full diagram with the agent in PIM's place) and `drake_insert/InsertControl-v0` (the
station and OCCT with the agent moving the Cartesian goal at 10 Hz, a pydrake DrakeGymEnv)."""

from gymnasium.envs.registration import register, registry

ATTEMPT_ID = "drake_insert/Attempt-v0"
INSERT_ID = "drake_insert/Insert-v0"
INSERT_CONTROL_ID = "drake_insert/InsertControl-v0"

if ATTEMPT_ID not in registry:
    register(
        id=ATTEMPT_ID,
        entry_point="drake_insert.gym.attempt:AttemptEnv",
        vector_entry_point="drake_insert.gym.attempt:AttemptVectorEnv",
    )
if INSERT_ID not in registry:
    register(id=INSERT_ID, entry_point="drake_insert.gym.insert:InsertEnv")
if INSERT_CONTROL_ID not in registry:
    register(id=INSERT_CONTROL_ID, entry_point="drake_insert.gym.control:InsertControlEnv", max_episode_steps=200)
