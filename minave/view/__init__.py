"""The browser live view (``minave view``): MAV3DSim's screen for SITL and the real aircraft.

A floor of its own above ``autopilot/`` (the daemon never imports it; it needs the ``view``
extra, aiohttp). The contract, room by room:
  * ``minave.view.telemetry`` — sans-IO: MAVLink messages in, the page's JSON snapshot out;
  * ``minave.view.server`` — the process: a pymavlink ground-station client (thread) and an aiohttp
    server of the page, its files and a WebSocket broadcasting snapshots at the view's rate
    (10 Hz by default) to every open tab; commands from the page come back over it;
  * ``minave/view/static`` — the page, no build step: plain JS, SVG instruments, a canvas map in local
    north-east metres (web tiles only when a URL is given), uPlot for the plots and three.js
    for the 3-D view, both shipped as the released files from the npm registry with their
    licences (``static/vendor``).
"""
