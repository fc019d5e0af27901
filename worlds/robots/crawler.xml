<!--
  Tracked crawler robot of the LeGO-LOAM-SM paper (Energies 2022):
  chassis 1.185 x 0.765 x 0.395 m (L x W x H), ground clearance 0.200 m,
  track width 0.150 m, 2 x 1000 W drives, step 0.150 m, slope >= 30 deg,
  total mass 120 kg (a payload up to 100 kg is a CrawlerParams knob).

  Frames (REP-103: x forward, y left, z up):
    body `crawler`  freejoint; origin on the ground-contact plane (the bottom of the
                    road wheels) under the chassis centre.
    site `base`     = the body origin (ground-contact plane, chassis centre).
    site `lidar`    centre of the LiDAR puck on top of the mast, lidar_height above the
                    chassis top (default 0.35 m -> 0.745 m above the ground), body axes.

  Tracks. Each track is 9 driven wheels of radius 0.125 m (ellipsoids 0.25 m in
  diameter and 0.15 m wide: one contact point each keeps mj_step cheap):
  7 overlapping road wheels at 0.1467 m pitch (the belt's underside has 24 mm
  scallops) and a raised front and rear idler (axle 0.24 m above the ground, front 8 mm
  inside the chassis ends) that meets a step edge below its axle like the sloped front
  run of a real track. In tests it climbs the paper's 0.15 m step and up to 0.22 m; the
  bumpers (0.25-0.395 m) stop anything taller.
  Road wheels are sprung (4000 N/m each, preloaded to zero static sag, ~0.7 of critical
  damping): a rigid row of wheels on stiff contacts carries its load at whichever wheels
  MuJoCo's solver picks (in a skid turn, the end wheels), which makes turning far too
  hard; springs give the even load of a real track (skid-steer ICR factor ~1.8 on flat
  ground with track friction 0.8, see
  CrawlerParams.track_separation_factor) and let the wheels follow bumps and edges.
  The payload sags the springs by about 1.8 mm per 10 kg.

  Drive. Joint equalities couple every wheel of a side to its middle road wheel (the
  belt), so the drive torque goes to whichever wheel has grip, as on a real track;
  without them a step edge stalls the one wheel that carries the robot.
  Every wheel has a velocity actuator (all wheels of a side get the same command):
  per side kv = 9 x 40 = 360 N m s/rad and a force limit of 9 x 30 = 270 N m
  (= 2160 N at the track). The armature is the motor inertia seen through the
  gearbox; kv_side * timestep / side inertia = 1.39 < 2 keeps the velocity loop stable
  also while the force is saturated (MuJoCo then integrates the actuator explicitly).

  Collisions: every geom is in group 3 (the LiDAR excludes group 3) with
  contype=2 conaffinity=1, so robot geoms touch world geoms (contype=conaffinity=1)
  but never each other.

  Solver: <option> below is what the robot was tuned with; sim.robot.add_crawler copies
  it onto the world spec (an attached child's options are otherwise ignored): implicitfast
  (joint damping, springs and actuator kv implicit), elliptic cones, Newton with a sparse
  Jacobian (about 2x faster than dense while the tracks slide in a turn).
  sim.robot.add_crawler also rewrites the mast/puck/site for CrawlerParams.lidar_height_m.
-->
<mujoco model="crawler">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="1"
          solver="Newton" jacobian="sparse" iterations="30" ls_iterations="15" tolerance="1e-8"/>

  <default>
    <default class="crawler">
      <geom group="3" contype="2" conaffinity="1" condim="3" friction="0.8 0.005 0.0001"
            rgba="0.85 0.55 0.1 1"/>
      <site group="3"/>
      <default class="wheel">
        <!-- armature: motor rotor inertia reflected through the gearbox -->
        <joint type="hinge" axis="0 1 0" armature="0.05" damping="0.05"/>
        <!-- track-ground friction: priority 1 makes the track's own friction the pair's
             (rubber on rock; a world geom with priority > 1 can still override it) -->
        <geom type="ellipsoid" size="0.125 0.075 0.125" mass="1.2"
              friction="0.8 0.005 0.0001" priority="1"
              rgba="0.15 0.15 0.15 1"/>
      </default>
      <default class="suspension">
        <!-- road-wheel suspension: 4000 N/m per wheel, preloaded so the static sag is zero -->
        <joint type="slide" axis="0 0 1" stiffness="4000" springref="-0.01724" damping="259"
               range="-0.04 0.04"/>
      </default>
      <default class="drive">
        <!-- ctrl = wheel speed, rad/s (0.125 m radius: 25 rad/s = 3.1 m/s belt speed) -->
        <velocity kv="40" ctrlrange="-25 25" forcerange="-30 30"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="crawler" childclass="crawler">
      <freejoint name="crawler"/>
      <!-- chassis incl. motors, batteries, mast and LiDAR: 98.4 kg, CoM 0.28 m above the
           ground, inertia of a uniform 1.10 x 0.765 x 0.25 m box; the 18 wheels add 21.6 kg -->
      <inertial pos="0 0 0.28" mass="98.4" diaginertia="5.311 10.435 14.721"/>
      <site name="base" pos="0 0 0" size="0.02"/>
      <!-- hull between the tracks: bottom at the 0.200 m ground clearance, top at 0.395 m -->
      <geom name="hull" type="box" size="0.55 0.2325 0.0975" pos="0 0 0.2975"/>
      <!-- track guards over the upper run of each track (collide with walls, never the floor) -->
      <geom name="left_guard" type="box" size="0.45 0.075 0.02" pos="0 0.3075 0.375"/>
      <geom name="right_guard" type="box" size="0.45 0.075 0.02" pos="0 -0.3075 0.375"/>
      <!-- bumpers flush with the chassis ends, over the idlers: a wall or a person meets a
           low-friction plate (priority: its friction wins) instead of a driven idler above
           its axle, which would climb the wall and flip the robot; steps up to 0.25 m
           still meet the idlers -->
      <geom name="front_bumper" type="box" size="0.0125 0.3825 0.0725" pos="0.58 0 0.3225"
            friction="0.2 0.005 0.0001" priority="1"/>
      <geom name="rear_bumper" type="box" size="0.0125 0.3825 0.0725" pos="-0.58 0 0.3225"
            friction="0.2 0.005 0.0001" priority="1"/>
      <!-- LiDAR mast (lidar_height_m above the chassis top), VLP-16-sized puck at the site -->
      <geom name="mast" type="cylinder" size="0.02 0.157" pos="0 0 0.552"/>
      <geom name="lidar_puck" type="cylinder" size="0.0515 0.036" pos="0 0 0.745"
            rgba="0.3 0.3 0.35 1"/>
      <site name="lidar" pos="0 0 0.745" size="0.02"/>
      <!-- left track: rear idler, road wheels rear to front, front idler -->
      <body name="left_idler_rear" pos="-0.4595 0.3075 0.24000">
        <joint name="left_idler_rear" class="wheel"/>
        <geom name="left_idler_rear" class="wheel"/>
      </body>
      <body name="left_road0" pos="-0.4400 0.3075 0.12500">
        <joint name="left_road0_susp" class="suspension"/>
        <joint name="left_road0" class="wheel"/>
        <geom name="left_road0" class="wheel"/>
      </body>
      <body name="left_road1" pos="-0.2933 0.3075 0.12500">
        <joint name="left_road1_susp" class="suspension"/>
        <joint name="left_road1" class="wheel"/>
        <geom name="left_road1" class="wheel"/>
      </body>
      <body name="left_road2" pos="-0.1467 0.3075 0.12500">
        <joint name="left_road2_susp" class="suspension"/>
        <joint name="left_road2" class="wheel"/>
        <geom name="left_road2" class="wheel"/>
      </body>
      <body name="left_road3" pos="0.0000 0.3075 0.12500">
        <joint name="left_road3_susp" class="suspension"/>
        <joint name="left_road3" class="wheel"/>
        <geom name="left_road3" class="wheel"/>
      </body>
      <body name="left_road4" pos="0.1467 0.3075 0.12500">
        <joint name="left_road4_susp" class="suspension"/>
        <joint name="left_road4" class="wheel"/>
        <geom name="left_road4" class="wheel"/>
      </body>
      <body name="left_road5" pos="0.2933 0.3075 0.12500">
        <joint name="left_road5_susp" class="suspension"/>
        <joint name="left_road5" class="wheel"/>
        <geom name="left_road5" class="wheel"/>
      </body>
      <body name="left_road6" pos="0.4400 0.3075 0.12500">
        <joint name="left_road6_susp" class="suspension"/>
        <joint name="left_road6" class="wheel"/>
        <geom name="left_road6" class="wheel"/>
      </body>
      <body name="left_idler_front" pos="0.4595 0.3075 0.24000">
        <joint name="left_idler_front" class="wheel"/>
        <geom name="left_idler_front" class="wheel"/>
      </body>
      <!-- right track: rear idler, road wheels rear to front, front idler -->
      <body name="right_idler_rear" pos="-0.4595 -0.3075 0.24000">
        <joint name="right_idler_rear" class="wheel"/>
        <geom name="right_idler_rear" class="wheel"/>
      </body>
      <body name="right_road0" pos="-0.4400 -0.3075 0.12500">
        <joint name="right_road0_susp" class="suspension"/>
        <joint name="right_road0" class="wheel"/>
        <geom name="right_road0" class="wheel"/>
      </body>
      <body name="right_road1" pos="-0.2933 -0.3075 0.12500">
        <joint name="right_road1_susp" class="suspension"/>
        <joint name="right_road1" class="wheel"/>
        <geom name="right_road1" class="wheel"/>
      </body>
      <body name="right_road2" pos="-0.1467 -0.3075 0.12500">
        <joint name="right_road2_susp" class="suspension"/>
        <joint name="right_road2" class="wheel"/>
        <geom name="right_road2" class="wheel"/>
      </body>
      <body name="right_road3" pos="0.0000 -0.3075 0.12500">
        <joint name="right_road3_susp" class="suspension"/>
        <joint name="right_road3" class="wheel"/>
        <geom name="right_road3" class="wheel"/>
      </body>
      <body name="right_road4" pos="0.1467 -0.3075 0.12500">
        <joint name="right_road4_susp" class="suspension"/>
        <joint name="right_road4" class="wheel"/>
        <geom name="right_road4" class="wheel"/>
      </body>
      <body name="right_road5" pos="0.2933 -0.3075 0.12500">
        <joint name="right_road5_susp" class="suspension"/>
        <joint name="right_road5" class="wheel"/>
        <geom name="right_road5" class="wheel"/>
      </body>
      <body name="right_road6" pos="0.4400 -0.3075 0.12500">
        <joint name="right_road6_susp" class="suspension"/>
        <joint name="right_road6" class="wheel"/>
        <geom name="right_road6" class="wheel"/>
      </body>
      <body name="right_idler_front" pos="0.4595 -0.3075 0.24000">
        <joint name="right_idler_front" class="wheel"/>
        <geom name="right_idler_front" class="wheel"/>
      </body>
    </body>
  </worldbody>

  <!-- the track belt: every wheel of a side turns with the middle road wheel -->
  <equality>
    <joint joint1="left_idler_rear" joint2="left_road3" polycoef="0 1 0 0 0"/>
    <joint joint1="left_road0" joint2="left_road3" polycoef="0 1 0 0 0"/>
    <joint joint1="left_road1" joint2="left_road3" polycoef="0 1 0 0 0"/>
    <joint joint1="left_road2" joint2="left_road3" polycoef="0 1 0 0 0"/>
    <joint joint1="left_road4" joint2="left_road3" polycoef="0 1 0 0 0"/>
    <joint joint1="left_road5" joint2="left_road3" polycoef="0 1 0 0 0"/>
    <joint joint1="left_road6" joint2="left_road3" polycoef="0 1 0 0 0"/>
    <joint joint1="left_idler_front" joint2="left_road3" polycoef="0 1 0 0 0"/>
    <joint joint1="right_idler_rear" joint2="right_road3" polycoef="0 1 0 0 0"/>
    <joint joint1="right_road0" joint2="right_road3" polycoef="0 1 0 0 0"/>
    <joint joint1="right_road1" joint2="right_road3" polycoef="0 1 0 0 0"/>
    <joint joint1="right_road2" joint2="right_road3" polycoef="0 1 0 0 0"/>
    <joint joint1="right_road4" joint2="right_road3" polycoef="0 1 0 0 0"/>
    <joint joint1="right_road5" joint2="right_road3" polycoef="0 1 0 0 0"/>
    <joint joint1="right_road6" joint2="right_road3" polycoef="0 1 0 0 0"/>
    <joint joint1="right_idler_front" joint2="right_road3" polycoef="0 1 0 0 0"/>
  </equality>

  <actuator>
    <velocity name="left_idler_rear" joint="left_idler_rear" class="drive"/>
    <velocity name="left_road0" joint="left_road0" class="drive"/>
    <velocity name="left_road1" joint="left_road1" class="drive"/>
    <velocity name="left_road2" joint="left_road2" class="drive"/>
    <velocity name="left_road3" joint="left_road3" class="drive"/>
    <velocity name="left_road4" joint="left_road4" class="drive"/>
    <velocity name="left_road5" joint="left_road5" class="drive"/>
    <velocity name="left_road6" joint="left_road6" class="drive"/>
    <velocity name="left_idler_front" joint="left_idler_front" class="drive"/>
    <velocity name="right_idler_rear" joint="right_idler_rear" class="drive"/>
    <velocity name="right_road0" joint="right_road0" class="drive"/>
    <velocity name="right_road1" joint="right_road1" class="drive"/>
    <velocity name="right_road2" joint="right_road2" class="drive"/>
    <velocity name="right_road3" joint="right_road3" class="drive"/>
    <velocity name="right_road4" joint="right_road4" class="drive"/>
    <velocity name="right_road5" joint="right_road5" class="drive"/>
    <velocity name="right_road6" joint="right_road6" class="drive"/>
    <velocity name="right_idler_front" joint="right_idler_front" class="drive"/>
  </actuator>
</mujoco>
