# positioner_bringup/player: replays a recorded sensor stream (positioner replay). Every
# parameter: positioner_bringup/parameters.py (PLAYER_PARAMETERS; docs/parameters.md).
player:
  ros__parameters:
    mode: lockstep                        # realtime | fast | lockstep
    topics: [/positioner/sensors]         # what is played back
    lockstep_topic: /positioner/sensors   # paced topic
    answer_topic: /positioner/coil_currents
    answer_timeout_s: 1.0                 # wait for the answer to each sample [s]
    wait_for_subscribers: 1
    wait_timeout_s: 20.0                  # for the subscribers and the start file [s]
    start_file: ''                        # if set: start once this file exists (the replay
                                          # creates it when every connection is matched)
