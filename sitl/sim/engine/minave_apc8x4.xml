<?xml version="1.0"?>
<!--
  APC 8x4E, D = 0.2032 m, P/D = 0.5. Measured UIUC data for this prop could not be
  retrieved (docs/airframe.md, section 3), so the coefficients are the same-pitch-ratio proxy:
  APC's predicted 9x4.5E curve read at J = 0.1 steps (docs/airframe.md, section 3).
  ixx: the physical value is ~3.8e-5 kg m^2; JSBSim's trim spins the BLDC motor up with a
  fixed 0.5 s internal step and fails below ~2e-4, so 3.8e-4 (10x) is used. Cost: the
  throttle response is ~0.4 s instead of ~0.06 s (docs/airframe.md, section 5).
-->
<propeller name="minave_apc8x4" version="1.1">
  <ixx unit="KG*M2"> 3.8e-4 </ixx>
  <diameter unit="IN"> 8.0 </diameter>
  <numblades> 2 </numblades>
  <constspeed> 0 </constspeed>
  <table name="C_THRUST" type="internal">
    <tableData>
      0.00  0.129
      0.10  0.121
      0.20  0.109
      0.30  0.094
      0.40  0.075
      0.50  0.054
      0.60  0.032
      0.70  0.007
      0.73  0.000
      0.90 -0.040
    </tableData>
  </table>
  <table name="C_POWER" type="internal">
    <tableData>
      0.00  0.067
      0.10  0.060
      0.20  0.054
      0.30  0.050
      0.40  0.044
      0.50  0.036
      0.60  0.025
      0.70  0.010
      0.73  0.006
      0.90 -0.010
    </tableData>
  </table>
</propeller>
