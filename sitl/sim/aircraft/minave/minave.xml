<?xml version="1.0"?>
<!--
  MINAVE I (Lanyu FPV-Raptor airframe, pusher), Flores, Lugo-Cardenas & Lozano, ICUAS 2013.
  Given: span 1.6 m, length 1.04 m, mass 0.95 kg, 1400 kV outrunner, 8x4 pusher prop, 3S.
  Estimated (no spec sheet of the airframe was found): wing area 0.30 m^2, chord 0.19 m,
  inertias 0.080 / 0.050 / 0.120 kg m^2.

  Aerodynamics: the non-dimensional Aerosonde set of Beard & McLain's mavsim_python
  (aerosonde_parameters.py; "Small Unmanned Aircraft", Princeton 2012), scaled to this
  airframe through its own S, b, c and the usual b/2V and c/2V rate normalisations.
  Changes from that set, per docs/airframe.md, section 2: a foam-plane drag polar
  CD = 0.035 + CL^2/(pi 0.8 8.53) + 0.0135 |de| + 0.1 |beta|, and a stall break at
  CLmax 1.10 (alpha 8.9 deg) falling to 0.8 CLmax. Moments are CG-referenced, so AERORP is
  at the CG. Thrust along +X body from a pusher mount 0.25 m aft of the CG on its line.
  Sign conventions (JSBSim's): + elevator trailing edge down, + aileron rolls right,
  + rudder yaws nose left.
-->
<fdm_config name="minave" version="2.0" release="BETA"
            xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
            xsi:noNamespaceSchemaLocation="http://jsbsim.sourceforge.net/JSBSim.xsd">
  <fileheader>
    <author>minave project</author>
    <description>MINAVE I fixed-wing MAV, 1.6 m span, electric pusher</description>
    <version>0.1</version>
  </fileheader>

  <metrics>
    <wingarea unit="M2"> 0.30 </wingarea>
    <wingspan unit="M"> 1.60 </wingspan>
    <chord unit="M"> 0.19 </chord>
    <htailarea unit="M2"> 0.05 </htailarea>
    <htailarm unit="M"> 0.55 </htailarm>
    <vtailarea unit="M2"> 0.03 </vtailarea>
    <vtailarm unit="M"> 0.55 </vtailarm>
    <location name="AERORP" unit="M"> <x> 0.35 </x> <y> 0 </y> <z> 0 </z> </location>
    <location name="EYEPOINT" unit="M"> <x> 0.35 </x> <y> 0 </y> <z> 0 </z> </location>
    <location name="VRP" unit="M"> <x> 0.35 </x> <y> 0 </y> <z> 0 </z> </location>
  </metrics>

  <mass_balance>
    <ixx unit="KG*M2"> 0.080 </ixx>
    <iyy unit="KG*M2"> 0.050 </iyy>
    <izz unit="KG*M2"> 0.120 </izz>
    <ixz unit="KG*M2"> 0.0 </ixz>
    <emptywt unit="KG"> 0.95 </emptywt>
    <location name="CG" unit="M"> <x> 0.35 </x> <y> 0 </y> <z> 0 </z> </location>
  </mass_balance>

  <!--
    Ground contacts: a belly lander's skids (JSBSim's structural frame: x aft from the nose,
    z up; the CG at x 0.35, z 0 on the wing's chord line). The fuselage's flat underside,
    10 cm wide and 8 cm below the chord line, rests on three points: NOSE and the two BELLY
    points 10 cm behind the CG, so it sits level (the nose carries a fifth of the weight).
    TAIL (the fin's underside, 5 cm below) touches first in a nose-high attitude of 1.7 deg
    over the belly, the wing tips (on the chord line, 0.8 m out) in a bank of 5.7 deg.
    Foam and plastic sliding on grass: static friction 0.5, dynamic 0.35 (a slide from
    10 m/s stops in about 15 m). The springs settle the 9.3 N aircraft 5 mm into its three
    points; their stiffness and damping are held where JSBSim's explicit integration at the
    100 Hz physics step stays stable for so light an airframe (every contact mode below
    70 rad/s, a damping rate below 40 /s): stiffer or more damped contacts set it rocking.
  -->
  <ground_reactions>
    <contact type="STRUCTURE" name="NOSE">
      <location unit="M"> <x> 0.0 </x> <y> 0 </y> <z> -0.08 </z> </location>
      <static_friction> 0.5 </static_friction> <dynamic_friction> 0.35 </dynamic_friction>
      <spring_coeff unit="N/M"> 600 </spring_coeff> <damping_coeff unit="N/M/SEC"> 8 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="BELLY_LEFT">
      <location unit="M"> <x> 0.45 </x> <y> -0.05 </y> <z> -0.08 </z> </location>
      <static_friction> 0.5 </static_friction> <dynamic_friction> 0.35 </dynamic_friction>
      <spring_coeff unit="N/M"> 600 </spring_coeff> <damping_coeff unit="N/M/SEC"> 8 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="BELLY_RIGHT">
      <location unit="M"> <x> 0.45 </x> <y> 0.05 </y> <z> -0.08 </z> </location>
      <static_friction> 0.5 </static_friction> <dynamic_friction> 0.35 </dynamic_friction>
      <spring_coeff unit="N/M"> 600 </spring_coeff> <damping_coeff unit="N/M/SEC"> 8 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="TAIL">
      <location unit="M"> <x> 1.00 </x> <y> 0 </y> <z> -0.05 </z> </location>
      <static_friction> 0.5 </static_friction> <dynamic_friction> 0.35 </dynamic_friction>
      <spring_coeff unit="N/M"> 300 </spring_coeff> <damping_coeff unit="N/M/SEC"> 4 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="LEFT_TIP">
      <location unit="M"> <x> 0.35 </x> <y> -0.80 </y> <z> 0 </z> </location>
      <static_friction> 0.5 </static_friction> <dynamic_friction> 0.35 </dynamic_friction>
      <spring_coeff unit="N/M"> 300 </spring_coeff> <damping_coeff unit="N/M/SEC"> 4 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="RIGHT_TIP">
      <location unit="M"> <x> 0.35 </x> <y> 0.80 </y> <z> 0 </z> </location>
      <static_friction> 0.5 </static_friction> <dynamic_friction> 0.35 </dynamic_friction>
      <spring_coeff unit="N/M"> 300 </spring_coeff> <damping_coeff unit="N/M/SEC"> 4 </damping_coeff>
    </contact>
  </ground_reactions>

  <!--
    The launcher (a hand, a catapult's rail, a bungee): a force at the CG, its magnitude and
    its direction (local NED) written at run time by the simulator (sitl.sim.launch), and a
    moment that holds the aircraft's attitude on the launch line while it pushes.
  -->
  <external_reactions>
    <force name="launch" frame="LOCAL" unit="N">
      <location unit="M"> <x> 0.35 </x> <y> 0 </y> <z> 0 </z> </location>
      <direction> <x> 1 </x> <y> 0 </y> <z> 0 </z> </direction>
    </force>
    <moment name="launch-hold" frame="BODY" unit="N*M">
      <direction> <x> 0 </x> <y> 1 </y> <z> 0 </z> </direction>
    </moment>
  </external_reactions>

  <propulsion>
    <engine file="minave_2212_1400kv">
      <thruster file="minave_apc8x4">
        <sense> 1 </sense>
        <location unit="M"> <x> 0.60 </x> <y> 0 </y> <z> 0 </z> </location>
        <orient unit="DEG"> <roll> 0 </roll> <pitch> 0 </pitch> <yaw> 0 </yaw> </orient>
      </thruster>
    </engine>
  </propulsion>

  <flight_control name="minave">
    <!-- The accelerometer (a-pilot) is read at EYEPOINT, placed at the CG. Servo lag: first-order, time constant ~0.067 s (c1 = 15 /s), for every surface. -->
    <channel name="Pitch">
      <summer name="fcs/pitch-cmd-sum">
        <input>fcs/elevator-cmd-norm</input>
        <input>fcs/pitch-trim-cmd-norm</input>
        <clipto> <min> -1 </min> <max> 1 </max> </clipto>
      </summer>
      <lag_filter name="fcs/elevator-servo">
        <input>fcs/pitch-cmd-sum</input>
        <c1> 15 </c1>
      </lag_filter>
      <aerosurface_scale name="fcs/elevator-control">
        <input>fcs/elevator-servo</input>
        <range> <min> -0.35 </min> <max> 0.35 </max> </range>
        <output>fcs/elevator-pos-rad</output>
      </aerosurface_scale>
    </channel>
    <channel name="Roll">
      <summer name="fcs/roll-cmd-sum">
        <input>fcs/aileron-cmd-norm</input>
        <input>fcs/roll-trim-cmd-norm</input>
        <clipto> <min> -1 </min> <max> 1 </max> </clipto>
      </summer>
      <lag_filter name="fcs/aileron-servo">
        <input>fcs/roll-cmd-sum</input>
        <c1> 15 </c1>
      </lag_filter>
      <aerosurface_scale name="fcs/aileron-control">
        <input>fcs/aileron-servo</input>
        <range> <min> -0.35 </min> <max> 0.35 </max> </range>
        <output>fcs/left-aileron-pos-rad</output>
      </aerosurface_scale>
    </channel>
    <channel name="Yaw">
      <summer name="fcs/yaw-cmd-sum">
        <input>fcs/rudder-cmd-norm</input>
        <input>fcs/yaw-trim-cmd-norm</input>
        <clipto> <min> -1 </min> <max> 1 </max> </clipto>
      </summer>
      <lag_filter name="fcs/rudder-servo">
        <input>fcs/yaw-cmd-sum</input>
        <c1> 15 </c1>
      </lag_filter>
      <aerosurface_scale name="fcs/rudder-control">
        <input>fcs/rudder-servo</input>
        <range> <min> -0.35 </min> <max> 0.35 </max> </range>
        <output>fcs/rudder-pos-rad</output>
      </aerosurface_scale>
    </channel>
  </flight_control>

  <aerodynamics>
    <!-- Named coefficients: a scenario's [aircraft.coefficients] overrides them by name. -->
    <property value="7.95">aero/coefficient/CLq</property>
    <property value="0.13">aero/coefficient/CLde</property>
    <property value="0.035">aero/coefficient/CD0</property>
    <property value="0.04664">aero/coefficient/CDi_k</property>
    <property value="0.0135">aero/coefficient/CDde</property>
    <property value="0.1">aero/coefficient/CDbeta</property>
    <property value="-0.98">aero/coefficient/CYbeta</property>
    <property value="0.075">aero/coefficient/CYda</property>
    <property value="0.19">aero/coefficient/CYdr</property>
    <property value="-0.13">aero/coefficient/Clbeta</property>
    <property value="-0.51">aero/coefficient/Clp</property>
    <property value="0.25">aero/coefficient/Clr</property>
    <property value="0.17">aero/coefficient/Clda</property>
    <property value="0.0024">aero/coefficient/Cldr</property>
    <property value="0.0135">aero/coefficient/Cm0</property>
    <property value="-2.74">aero/coefficient/Cmalpha</property>
    <property value="-38.21">aero/coefficient/Cmq</property>
    <property value="-0.99">aero/coefficient/Cmde</property>
    <property value="0.073">aero/coefficient/Cnbeta</property>
    <property value="0.069">aero/coefficient/Cnp</property>
    <property value="-0.095">aero/coefficient/Cnr</property>
    <property value="-0.011">aero/coefficient/Cnda</property>
    <property value="-0.069">aero/coefficient/Cndr</property>
    <axis name="LIFT">
      <function name="aero/force/lift_alpha">
        <description>Lift from alpha with the stall break (CL0 0.23, CLalpha 5.61, CLmax 1.10)</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <table>
            <independentVar lookup="row">aero/alpha-rad</independentVar>
            <tableData>
              -0.50  -1.10
              -0.2370 -1.10
               0.000  0.230
               0.155  1.100
               0.210  0.880
               0.600  0.880
               1.570  0.000
            </tableData>
          </table>
        </product>
      </function>
      <function name="aero/force/lift_q">
        <description>Lift due to pitch rate, CLq 7.95</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>aero/ci2vel</property>
          <property>velocities/q-aero-rad_sec</property>
          <property>aero/coefficient/CLq</property>
        </product>
      </function>
      <function name="aero/force/lift_elevator">
        <description>Lift due to elevator, CLde 0.13</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>fcs/elevator-pos-rad</property>
          <property>aero/coefficient/CLde</property>
        </product>
      </function>
    </axis>

    <axis name="DRAG">
      <function name="aero/force/drag_polar">
        <description>CD0 0.035 plus induced drag, e 0.8, AR 8.53</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <sum>
            <property>aero/coefficient/CD0</property>
            <product>
              <property>aero/cl-squared</property>
              <property>aero/coefficient/CDi_k</property>
            </product>
          </sum>
        </product>
      </function>
      <function name="aero/force/drag_elevator">
        <description>Drag due to elevator deflection, 0.0135 per rad</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <abs><property>fcs/elevator-pos-rad</property></abs>
          <property>aero/coefficient/CDde</property>
        </product>
      </function>
      <function name="aero/force/drag_beta">
        <description>Drag due to sideslip, 0.1 per rad</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <abs><property>aero/beta-rad</property></abs>
          <property>aero/coefficient/CDbeta</property>
        </product>
      </function>
    </axis>

    <axis name="SIDE">
      <function name="aero/force/side_beta">
        <description>CYbeta -0.98</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>aero/beta-rad</property>
          <property>aero/coefficient/CYbeta</property>
        </product>
      </function>
      <function name="aero/force/side_aileron">
        <description>CYda 0.075</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>fcs/left-aileron-pos-rad</property>
          <property>aero/coefficient/CYda</property>
        </product>
      </function>
      <function name="aero/force/side_rudder">
        <description>CYdr 0.19</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>fcs/rudder-pos-rad</property>
          <property>aero/coefficient/CYdr</property>
        </product>
      </function>
    </axis>

    <axis name="ROLL">
      <function name="aero/moment/roll">
        <description>Clbeta -0.13, Clp -0.51, Clr 0.25, Clda 0.17, Cldr 0.0024</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <sum>
            <product><property>aero/beta-rad</property><property>aero/coefficient/Clbeta</property></product>
            <product><property>aero/bi2vel</property><property>velocities/p-aero-rad_sec</property><property>aero/coefficient/Clp</property></product>
            <product><property>aero/bi2vel</property><property>velocities/r-aero-rad_sec</property><property>aero/coefficient/Clr</property></product>
            <product><property>fcs/left-aileron-pos-rad</property><property>aero/coefficient/Clda</property></product>
            <product><property>fcs/rudder-pos-rad</property><property>aero/coefficient/Cldr</property></product>
          </sum>
        </product>
      </function>
    </axis>

    <axis name="PITCH">
      <function name="aero/moment/pitch">
        <description>Cm0 0.0135, Cmalpha -2.74, Cmq -38.21, Cmde -0.99</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <sum>
            <property>aero/coefficient/Cm0</property>
            <product><property>aero/alpha-rad</property><property>aero/coefficient/Cmalpha</property></product>
            <product><property>aero/ci2vel</property><property>velocities/q-aero-rad_sec</property><property>aero/coefficient/Cmq</property></product>
            <product><property>fcs/elevator-pos-rad</property><property>aero/coefficient/Cmde</property></product>
          </sum>
        </product>
      </function>
    </axis>

    <axis name="YAW">
      <function name="aero/moment/yaw">
        <description>Cnbeta 0.073, Cnp 0.069, Cnr -0.095, Cnda -0.011, Cndr -0.069</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <sum>
            <product><property>aero/beta-rad</property><property>aero/coefficient/Cnbeta</property></product>
            <product><property>aero/bi2vel</property><property>velocities/p-aero-rad_sec</property><property>aero/coefficient/Cnp</property></product>
            <product><property>aero/bi2vel</property><property>velocities/r-aero-rad_sec</property><property>aero/coefficient/Cnr</property></product>
            <product><property>fcs/left-aileron-pos-rad</property><property>aero/coefficient/Cnda</property></product>
            <product><property>fcs/rudder-pos-rad</property><property>aero/coefficient/Cndr</property></product>
          </sum>
        </product>
      </function>
    </axis>
  </aerodynamics>
</fdm_config>
