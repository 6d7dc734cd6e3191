"""The parameter tables of the recorder and player nodes (pure, no rclpy).

One row per parameter (name, default, description with unit, range or choices), declared once
by :mod:`positioner_bringup.recorder_node` / :mod:`positioner_bringup.player_node`; all are
read once at start (read-only). ``docs/parameters.md`` is generated from them
(:mod:`positioner_bringup.parameter_docs`).
"""

from __future__ import annotations

from positioner_runtime.parameter_spec import ParameterSpec

COMPRESSIONS = ('none', 'zstd')
"""The recorder's bag compressions (``'zstd'``: MCAP chunk compression)."""
PLAYER_MODES = ('realtime', 'fast', 'lockstep')
"""How the player paces the messages it publishes."""

RECORDER_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec(
        'topics',
        ('',),
        'topics to record; each is subscribed once it appears on the graph',
        required=True,
    ),
    ParameterSpec('output', 'bag', 'bag directory to write [path]; must not exist'),
    ParameterSpec('compression', 'none', 'bag compression', choices=COMPRESSIONS),
    ParameterSpec('description', '', "the bag's description (in its metadata)"),
    ParameterSpec(
        'custom_data',
        ('',),
        "key=value entries of the bag's custom data (the run's parameters); '' entries skipped",
    ),
    ParameterSpec(
        'discovery_period_s',
        0.5,
        'period of the re-check for wanted topics that appear late [s] (wall clock)',
        0.001,
        3600.0,
    ),
    ParameterSpec('flush_period_s', 0.25, 'bag flush period [s] (wall clock)', 0.001, 3600.0),
    ParameterSpec(
        'expect_publishers',
        ('',),
        'topic=count entries: once its subscription on topic has matched count publishers, the '
        'topic is listed on the latched /positioner/recorder/ready (a lockstep loop starts '
        "after it); '' entries skipped",
    ),
)
"""The recorder's parameters (read-only)."""

PLAYER_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec('bag', '', 'bag directory to play [path]'),
    ParameterSpec('topics', ('',), "topics to play; [''] = every topic of the bag"),
    ParameterSpec(
        'mode',
        'realtime',
        "pacing: 'realtime' (the recorded timing over rate), 'fast' (at once), 'lockstep' "
        '(each lockstep_topic message waits for its answer)',
        choices=PLAYER_MODES,
    ),
    ParameterSpec('rate', 1.0, 'realtime: speed factor [1]', constraints='> 0'),
    ParameterSpec('lockstep_topic', '/positioner/sensors', 'lockstep: the paced topic'),
    ParameterSpec(
        'answer_topic',
        '/positioner/coil_currents',
        'lockstep: the topic whose sample_index answers a paced message',
    ),
    ParameterSpec(
        'answer_timeout_s',
        1.0,
        'lockstep: longest wait for the answer to one message [s]',
        0.0,
        3600.0,
    ),
    ParameterSpec(
        'wait_for_subscribers',
        0,
        'publish only once every topic has this many subscribers (up to wait_timeout_s) [1]; '
        '0 = at once',
        0,
        1000,
    ),
    ParameterSpec(
        'wait_timeout_s',
        10.0,
        'longest wait for the subscribers and the start file [s]',
        0.0,
        86400.0,
    ),
    ParameterSpec(
        'start_file',
        '',
        'the first message waits (up to wait_timeout_s) until this file exists [path]; '
        "'' = no wait (a supervisor creates it once every connection is matched)",
    ),
)
"""The player's parameters (read-only)."""

LOOP_STAGES = ('sim', 'driver')
"""What the loop host owns as its stage: the simulator or the coil driver."""

LOOP_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec(
        'stage',
        'sim',
        "the stage the loop host owns: 'sim' (the simulator; parameters of node sim) or "
        "'driver' (the coil driver and its DAQ backend; parameters of node driver)",
        choices=LOOP_STAGES,
    ),
    ParameterSpec(
        'wait_for_topics',
        ('',),
        'before the first sample, wait (up to wait_for_subscribers_s) until each of these '
        'topics published by the host has a subscriber and the recorder lists it on its '
        "latched /positioner/recorder/ready (its reader matched the host); [''] = no wait",
    ),
    ParameterSpec(
        'wait_for_subscribers_s',
        60.0,
        'longest wait for the wait_for_topics subscribers and recorder [s] (wall clock)',
        0.0,
        3600.0,
    ),
    ParameterSpec(
        'diagnostics_period_s',
        1.0,
        "period of the loop's timing on /diagnostics (samples, late samples, latency) [s] "
        '(wall clock)',
        0.01,
        3600.0,
    ),
    ParameterSpec(
        'min_answered_fraction',
        0.5,
        'driver stage: the loop lands an armed platen when fewer of the samples of the last '
        'overrun_window_s were answered within their period (samples it skipped or never '
        'saw count as not answered); 0 = never [1]',
        0.0,
        1.0,
    ),
    ParameterSpec(
        'overrun_window_s',
        1.0,
        'driver stage: the window of min_answered_fraction [s] (of samples at rate_hz)',
        0.01,
        60.0,
    ),
)
"""The loop host's own parameters (node loop, read-only); its components' parameters are
those of nodes sim or driver, pose_estimator and controller."""
