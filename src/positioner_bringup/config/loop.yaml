# positioner_bringup/loop: the loop host (stage + pose_estimator + controller in one process,
# one loop). Its components read their own files (sim.yaml or driver.yaml, pose_estimator.yaml,
# controller.yaml). Every parameter: positioner_bringup/parameters.py (LOOP_PARAMETERS;
# docs/parameters.md).
loop:
  ros__parameters:
    stage: sim                    # sim | driver
    wait_for_topics: ['']         # topics that need a subscriber (a recorder) before sample 0
    wait_for_subscribers_s: 60.0  # longest wait for them [s]
    diagnostics_period_s: 1.0     # loop timing on /diagnostics [s]
