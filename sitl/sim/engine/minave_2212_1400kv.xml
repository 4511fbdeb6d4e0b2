<?xml version="1.0"?>
<!--
  1400 kV 2212-class outrunner on a 3S pack (MINAVE I, seed Table I).
  Kv is the given figure. Coil resistance 0.15 ohm is calibrated so that full throttle at
  11.1 V gives about 8 N (~820 g) static thrust with minave_apc8x4 (docs/airframe.md, section 4:
  vendors list 0.07-0.15 ohm). No-load current 0.8 A is within the 0.5-1.0 A vendor range.
  JSBSim's model: voltage = maxvolts x throttle (a linear ESC), no current limit.
-->
<brushless_dc_motor name="minave_2212_1400kv">
  <velocityconstant> 1400 </velocityconstant>
  <coilresistance> 0.15 </coilresistance>
  <noloadcurrent> 0.8 </noloadcurrent>
  <maxvolts> 11.1 </maxvolts>
</brushless_dc_motor>
