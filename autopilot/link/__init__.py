"""The MAVLink link: the only package that knows MAVLink (pymavlink's generated codec).

The seam, in one place:

* ``core.LinkCore(vehicle, ...)`` is sans-IO. ``open_channel(name)`` gives a
  ``channel.Channel``; ``receive_bytes(channel, data, now_us)`` takes what arrived on it;
  ``poll(now_us)`` does the timed work; each channel's ``outbox`` holds the messages to send
  and ``Channel.drain()`` encodes them. ``now_us`` is the vehicle clock, the only clock any
  protocol timeout reads.
* ``adapter.MavlinkAdapter`` joins transports (``transports``: UDP, serial, sink, memory) to
  the core's channels and is the daemon's telemetry task (``service(now_us)``); the tlog
  records what every channel received and what the sink channel sent.
* ``loopback.GroundStation`` is an in-memory ground station for in-process tests.

The rooms: ``streams`` (the telemetry table), ``commands`` (the command table),
``param_protocol``, ``mission_protocol`` (mission, fence and rally), ``ftp`` (MAVLink FTP),
``signing``, ``tlog``. The rooms depend on ``context.LinkContext`` (what they may ask of
the link), which the core implements: the core imports the rooms, never the other way.
The vehicle is reached through its public methods only. The ground
station's side, for the replays, benches and the browser view: ``ftp_client`` (reading a
file) and ``mission_client`` (reading a mission, fence or rally list).
"""
