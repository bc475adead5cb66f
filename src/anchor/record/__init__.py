"""Record episodes to MCAP (rosbag2) and replay them offline (extra ``ros``: rosbags, mcap).

- :mod:`anchor.record.tap`: :func:`~anchor.record.tap.tap_robot` reports every adapter result.
- :mod:`anchor.record.messages`: conversions between anchor's types and ROS 2 messages.
- :mod:`anchor.record.bag`: :class:`~anchor.record.bag.Recorder` and
  :func:`~anchor.record.bag.read_recording`.
- :mod:`anchor.record.replay`: :class:`~anchor.record.replay.ReplayPerception` and
  :func:`~anchor.record.replay.replay` (``anchor replay DIR``).
"""
