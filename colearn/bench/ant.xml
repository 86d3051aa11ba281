<!--
  The Ant of PyBullet's mjcf/ant.xml (pybullet_data/mjcf/ant.xml) in the
  paper's setting, for MuJoCo: the peer that `sim-proc bench --compare mujoco`
  times against colearn's rapier Ant (crates/robot/src/ant.rs). The geometry,
  the bodies, the joint axes and ranges and the geom defaults are ant.xml's.
  What changed, and why:

  * option: timestep 0.01 (ant.xml says 0.05; the paper steps at 0.01,
    100 steps per 1 s period) with ant.xml's RK4. Everything else is MuJoCo's
    default solver (Newton, pyramidal cones), as "MuJoCo's own Ant".
  * The torso gets a free joint (PyBullet's copy has it commented out, since
    PyBullet makes the base free itself) and a floor plane is added (PyBullet
    loads its own plane).
  * Contacts, robot with the floor only, as in ant.rs: every robot geom has
    contype 1 conaffinity 0 (ant.xml's conaffinity 0), the floor contype 0
    conaffinity 1, so two robot geoms never collide and the floor touches all
    13 of them. condim 3 (sliding friction only: rapier has no torsional or
    rolling friction). Friction 1 (the paper's, Sec. V-B; ant.xml says 1.5):
    the floor has priority 1, so its friction coefficient is the contact's,
    like rapier's multiply rule with the robot at 1 (mujoco_bench.py can set
    another floor friction). margin 0 (ant.xml says 0.01): with a margin
    MuJoCo holds geoms that far above the floor, rapier rests them on it.
  * Joints: ant.xml's damping 1, armature 1, hips about z in -40..40 deg.
    Knees ("ankle_k" here, as in ant.xml) keep ant.xml's axes and ranges:
      leg 1 (+x,+y) axis (-1, 1,0) range   30..100   q = +flexion
      leg 2 (-x,+y) axis ( 1, 1,0) range -100..-30   q = -flexion
      leg 3 (-x,-y) axis (-1, 1,0) range -100..-30   q = -flexion
      leg 4 (+x,-y) axis ( 1, 1,0) range   30..100   q = +flexion
    Why: rapier's knee axis is z x d for a leg along d, and a positive
    angle about it bends the shin down (flexion 30..100 deg on every leg).
    z x d is (-1,1,0) for leg 1, (-1,-1,0) for leg 2, (1,-1,0) for leg 3 and
    (1,1,0) for leg 4; ant.xml's axes are (-1,1,0), (1,1,0), (-1,1,0),
    (1,1,0): the same for legs 1 and 4, opposite for legs 2 and 3, which is why
    their ranges are negated. So the knee's MuJoCo angle is sign x colearn's
    flexion, sign = +1, -1, -1, +1 for legs 1..4; mujoco_bench.py reads the
    sign off the range (negative range: sign -1). The hips' axes are +z in
    both, so hip angles are the same numbers.
  * Density 5 and inertia from the geoms: 0.91 kg in all, as in ant.rs.
  * Actuators: 8, in colearn's gene order (leg-major, hip then knee, legs in
    ant.xml's body order = ant.rs LEG_DIRECTIONS), not ant.xml's order (which
    starts with leg 4). ant.xml's are <motor gear="150">; here they are
    <position> servos that ARE Eq. 54 in N m with one action unit = 250 N m
    (PyBullet's Ant: power 2.5 x power_coef 100; colearn's
    PYBULLET_TORQUE_PER_ACTION):
        kp = Kp x 250, kv = Kd x 250, force clamped to +-250 (the +-1 clamp),
        hips Kp 1.43 Kd 0.072 -> kp 357.5 kv 18,
        knees Kp 1.637 Kd 0.082 -> kp 409.25 kv 20.5.
    MuJoCo's position servo is kp (ctrl - q) - kv qdot; mujoco_bench.py sets
    ctrl = target + (Kd / Kp) x target_rate, which makes it exactly
    Kp (target - q) + Kd (target_rate - qdot) of Eq. 54, the target's rate
    included as colearn's rapier motor includes it.
    Why <position> rather than <motor gear 250> with the PD computed in
    Python: (1) MuJoCo then evaluates the PD inside the step, at every RK4
    stage, as rapier solves its motor inside its step (implicitly), rather
    than holding a sampled torque for 10 ms; (2) Python does one 8-number copy
    per step instead of reading the state and computing the PD, so the timing
    measures MuJoCo, not the Python interpreter. The force law is the same.
    colearn's calibrated robot uses 25 N m per action unit
    (TORQUE_PER_ACTION), not 250: mujoco_bench.py's "torque_per_action"
    rescales kp, kv and the clamp at load time to match it.
  * Keyframe "stand": colearn's reset pose (ant.rs reset_height): hips 0,
    knees at mid-range flexion 65 deg, torso centre at
    shin length x sin(65 deg) + limb radius + 5 mm
    = 0.4 sqrt(2) x 0.906308 + 0.08 + 0.005 = 0.597685, so the feet start 5 mm
    above the floor. mujoco_bench.py computes this pose from the model itself
    and checks that this keyframe agrees.
-->
<mujoco model="ant">
  <compiler angle="degree" coordinate="local" inertiafromgeom="true"/>
  <option integrator="RK4" timestep="0.01" gravity="0 0 -9.81"/>
  <default>
    <joint armature="1" damping="1" limited="true"/>
    <geom contype="1" conaffinity="0" condim="3" density="5.0" friction="1 0.005 0.0001" margin="0" rgba="0.8 0.6 0.4 1"/>
    <position forcelimited="true" forcerange="-250 250" ctrllimited="false"/>
  </default>
  <worldbody>
    <light directional="true" pos="0 0 3" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="0 0 0.05" contype="0" conaffinity="1" priority="1" friction="1 0.005 0.0001" rgba="0.9 0.9 0.9 1"/>
    <body name="torso" pos="0 0 0.5976851056446308">
      <freejoint name="root"/>
      <geom name="torso_geom" pos="0 0 0" size="0.25" type="sphere"/>
      <body name="front_left_leg" pos="0 0 0">
        <geom fromto="0.0 0.0 0.0 0.2 0.2 0.0" name="aux_1_geom" size="0.08" type="capsule"/>
        <body name="aux_1" pos="0.2 0.2 0">
          <joint axis="0 0 1" name="hip_1" pos="0.0 0.0 0.0" range="-40 40" type="hinge"/>
          <geom fromto="0.0 0.0 0.0 0.2 0.2 0.0" name="left_leg_geom" size="0.08" type="capsule"/>
          <body pos="0.2 0.2 0" name="front_left_foot">
            <joint axis="-1 1 0" name="ankle_1" pos="0.0 0.0 0.0" range="30 100" type="hinge"/>
            <geom fromto="0.0 0.0 0.0 0.4 0.4 0.0" name="left_ankle_geom" size="0.08" type="capsule"/>
          </body>
        </body>
      </body>
      <body name="front_right_leg" pos="0 0 0">
        <geom fromto="0.0 0.0 0.0 -0.2 0.2 0.0" name="aux_2_geom" size="0.08" type="capsule"/>
        <body name="aux_2" pos="-0.2 0.2 0">
          <joint axis="0 0 1" name="hip_2" pos="0.0 0.0 0.0" range="-40 40" type="hinge"/>
          <geom fromto="0.0 0.0 0.0 -0.2 0.2 0.0" name="right_leg_geom" size="0.08" type="capsule"/>
          <body pos="-0.2 0.2 0" name="front_right_foot">
            <joint axis="1 1 0" name="ankle_2" pos="0.0 0.0 0.0" range="-100 -30" type="hinge"/>
            <geom fromto="0.0 0.0 0.0 -0.4 0.4 0.0" name="right_ankle_geom" size="0.08" type="capsule"/>
          </body>
        </body>
      </body>
      <body name="left_back_leg" pos="0 0 0">
        <geom fromto="0.0 0.0 0.0 -0.2 -0.2 0.0" name="aux_3_geom" size="0.08" type="capsule"/>
        <body name="aux_3" pos="-0.2 -0.2 0">
          <joint axis="0 0 1" name="hip_3" pos="0.0 0.0 0.0" range="-40 40" type="hinge"/>
          <geom fromto="0.0 0.0 0.0 -0.2 -0.2 0.0" name="back_leg_geom" size="0.08" type="capsule"/>
          <body pos="-0.2 -0.2 0" name="left_back_foot">
            <joint axis="-1 1 0" name="ankle_3" pos="0.0 0.0 0.0" range="-100 -30" type="hinge"/>
            <geom fromto="0.0 0.0 0.0 -0.4 -0.4 0.0" name="third_ankle_geom" size="0.08" type="capsule"/>
          </body>
        </body>
      </body>
      <body name="right_back_leg" pos="0 0 0">
        <geom fromto="0.0 0.0 0.0 0.2 -0.2 0.0" name="aux_4_geom" size="0.08" type="capsule"/>
        <body name="aux_4" pos="0.2 -0.2 0">
          <joint axis="0 0 1" name="hip_4" pos="0.0 0.0 0.0" range="-40 40" type="hinge"/>
          <geom fromto="0.0 0.0 0.0 0.2 -0.2 0.0" name="rightback_leg_geom" size="0.08" type="capsule"/>
          <body pos="0.2 -0.2 0" name="right_back_foot">
            <joint axis="1 1 0" name="ankle_4" pos="0.0 0.0 0.0" range="30 100" type="hinge"/>
            <geom fromto="0.0 0.0 0.0 0.4 -0.4 0.0" name="fourth_ankle_geom" size="0.08" type="capsule"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <!-- Eq. 54 x 250 N m per action unit; gene order (motor m = genes 3m..3m+2). -->
    <position name="hip_1"   joint="hip_1"   kp="357.5"  kv="18"/>
    <position name="ankle_1" joint="ankle_1" kp="409.25" kv="20.5"/>
    <position name="hip_2"   joint="hip_2"   kp="357.5"  kv="18"/>
    <position name="ankle_2" joint="ankle_2" kp="409.25" kv="20.5"/>
    <position name="hip_3"   joint="hip_3"   kp="357.5"  kv="18"/>
    <position name="ankle_3" joint="ankle_3" kp="409.25" kv="20.5"/>
    <position name="hip_4"   joint="hip_4"   kp="357.5"  kv="18"/>
    <position name="ankle_4" joint="ankle_4" kp="409.25" kv="20.5"/>
  </actuator>
  <keyframe>
    <!-- free joint (x y z, quaternion), then hip_1 ankle_1 ... hip_4 ankle_4 in
         radians: knees at 65 deg flexion = sign x 1.1344640137963142. -->
    <key name="stand" qpos="0 0 0.5976851056446308 1 0 0 0
                            0  1.1344640137963142
                            0 -1.1344640137963142
                            0 -1.1344640137963142
                            0  1.1344640137963142"/>
  </keyframe>
</mujoco>
