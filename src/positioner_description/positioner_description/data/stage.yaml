# The stage description: the one source of truth for geometry, mass properties, actuator layout,
# sensor mounts and limits of the positioner. Every package loads it through
# positioner_description.load_stage(); no other file may repeat these numbers.
#
# Units: SI throughout (m, kg, kg m^2, s, A, ohm, N, W, rad).
# Frames: the stator (world) frame has its origin at the platen's centre of mass when the platen
# rests at its initial position (pose zero), z up. The body frame is fixed to the platen at its
# centre of mass and coincides with the stator frame at pose zero. Pose = (x, y, z, psi, phi,
# theta); psi, phi, theta rotate about x, y, z; R = Rz(theta) @ Ry(phi) @ Rx(psi).
#
# Values marked "paper" come from the paper; every other value is a choice documented in
# docs/stage.md with its reason.
schema_version: 1
gravity_m_s2: 9.80665

platen:
  mass_kg: 0.407                                   # paper, sec. 3.4
  inertia_kg_m2: [4.635e-4, 4.551e-4, 9.176e-4]    # paper, Ixx Iyy Izz about the centre of mass
  size_m: [0.150, 0.150, 0.003]                    # paper, sec. 2 (aluminium plate)

# Operating envelope of the platen's pose (travel 3 x 3 x 4 mm: paper abstract).
travel:
  lower: [-1.5e-3, -1.5e-3, 0.0, -5.0e-3, -5.0e-3, -5.0e-3]
  upper: [1.5e-3, 1.5e-3, 4.0e-3, 5.0e-3, 5.0e-3, 5.0e-3]
  # z = 0 is the mechanical rest (the platen sits on end stops there, see docs/stage.md).

operating_point:
  pose: [0.0, 0.0, 2.0e-3, 0.0, 0.0, 0.0]          # paper sec. 4/5.1: levitated at Z = 2 mm
  air_gap_m: 5.0e-3                                 # paper sec. 4: every air gap 5 mm here
  vertical_hover_current_a: 0.055                   # paper sec. 5.1: 55 mA per vertical coil

buoyancy:
  offload_fraction: 0.95          # paper sec. 2: fluid carries ~95 % of the weight (at Z = 2 mm)
  fluid_density_kg_m3: 1000.0
  cylinder_radius_m: 0.020
  # cylinder axis positions (x, y) in the body frame; the cylinders hang below the platen
  cylinder_positions_m: [[0.055, 0.055], [-0.055, 0.055], [-0.055, -0.055], [0.055, -0.055]]
  cylinder_length_m: 0.110

damping:
  # eq. 7: linear fluid damping per cylinder (translational) and per axis (rotational)
  linear_per_cylinder_n_s_m: [0.25, 0.25, 0.50]     # b_x, b_y, b_z
  rotational_n_m_s_rad: [6.0e-3, 6.0e-3, 6.0e-3]    # b_psi, b_phi, b_theta
  # eq. 1-2: quadratic drag b_c = 0.5 rho A C_d per cylinder, lateral and axial
  quadratic_per_cylinder_n_s2_m2: [1.85, 1.85, 0.57]
  # eq. 7: d_couple, depth of the cylinders' centre of drag below the centre of mass
  couple_depth_m: 0.040

coils:
  resistance_ohm: 3.94            # paper sec. 5.1
  inductance_h: 2.0e-3
  amplifier_bandwidth_hz: 2000.0  # closed-loop bandwidth of the current amplifiers
  current_limit_a: 0.5            # per-coil |i| limit (safety and allocation)
  slew_limit_a_s: 200.0           # per-coil |di/dt| limit enforced by the driver
  total_power_limit_w: 4.0        # sum of i^2 R over all eight coils

# Limits every setpoint trajectory must respect (positioner_control.trajectory checks them before
# moving). Capacity per axis at the operating point, all coils at current_limit_a (0.5 A):
# x, y: 2 x 0.60 N/A x 0.5 A = 0.60 N -> 1.47 m/s^2; z: 4 x 0.91 N/A x 0.5 A - 0.20 N net weight
# = 1.6 N -> 4.0 m/s^2; psi, phi: ~0.054 N m -> ~118 rad/s^2; theta: 0.072 N m -> 78 rad/s^2.
# The limits use < 7 % of it (x 6.8 %, z 2.5 %, theta 6.4 %), leaving the rest for disturbance
# rejection; load_stage checks that they fit. At the velocity limits the linear fluid drag is
# <= 0.02 N (4 cylinders x 0.5 N s/m x 10 mm/s); they are ~6x the paper's fastest motion
# (1.6 mm/s peak of the Y sine).
motion_limits:
  max_velocity: [10.0e-3, 10.0e-3, 10.0e-3, 50.0e-3, 50.0e-3, 50.0e-3]    # m/s, rad/s
  max_acceleration: [0.1, 0.1, 0.1, 5.0, 5.0, 5.0]                       # m/s^2, rad/s^2

actuators:
  # eq. 5: f = k_u(g) * u along the force direction (stator frame), applied at the magnet.
  # k_u(g) = k_u0 * exp(-(g - g0) / gap_decay_length); the paper's k_d d term is the tangent
  # of this law at the operating point (k_d = dk_u/dg * u0). Coil order is eq. 6's.
  rectangular:
    k_u0_n_a: 0.60
    gap_decay_length_m: 8.0e-3
  cylindrical:
    # k_u0 is derived from the 55 mA hover (see positioner_description.stage), not set here.
    gap_decay_length_m: 8.0e-3
  layout:
    - {name: x1, kind: rectangular, magnet_m: [0.075, -0.060, 0.0], force_dir: [1, 0, 0],
       coil_face_normal: [-1, 0, 0]}
    - {name: x2, kind: rectangular, magnet_m: [-0.075, 0.060, 0.0], force_dir: [1, 0, 0],
       coil_face_normal: [1, 0, 0]}
    - {name: y1, kind: rectangular, magnet_m: [0.060, 0.075, 0.0], force_dir: [0, 1, 0],
       coil_face_normal: [0, -1, 0]}
    - {name: y2, kind: rectangular, magnet_m: [-0.060, -0.075, 0.0], force_dir: [0, 1, 0],
       coil_face_normal: [0, 1, 0]}
    - {name: z1, kind: cylindrical, magnet_m: [0.060, 0.0, -0.0015], force_dir: [0, 0, 1],
       coil_face_normal: [0, 0, 1]}
    - {name: z2, kind: cylindrical, magnet_m: [-0.060, 0.0, -0.0015], force_dir: [0, 0, 1],
       coil_face_normal: [0, 0, 1]}
    - {name: z3, kind: cylindrical, magnet_m: [0.0, -0.060, -0.0015], force_dir: [0, 0, 1],
       coil_face_normal: [0, 0, 1]}
    - {name: z4, kind: cylindrical, magnet_m: [0.0, 0.060, -0.0015], force_dir: [0, 0, 1],
       coil_face_normal: [0, 0, 1]}

sensors:
  # Optical displacement sensors fixed to the stator. Each measures the distance along its beam
  # from its mount point to a flat target (reflector) fixed to the platen.
  noise_rms_m: 2.0e-6
  resolution_m: 1.0e-6
  range_m: [4.0e-3, 16.0e-3]
  layout:
    - {name: s1, mount_m: [0.065, 0.065, 0.0135], beam_dir: [0, 0, -1],
       target_point_m: [0.065, 0.065, 0.0015], target_normal: [0, 0, 1]}
    - {name: s2, mount_m: [-0.065, 0.065, 0.0135], beam_dir: [0, 0, -1],
       target_point_m: [-0.065, 0.065, 0.0015], target_normal: [0, 0, 1]}
    - {name: s3, mount_m: [0.0, -0.065, 0.0135], beam_dir: [0, 0, -1],
       target_point_m: [0.0, -0.065, 0.0015], target_normal: [0, 0, 1]}
    - {name: s4, mount_m: [-0.085, 0.030, 0.002], beam_dir: [1, 0, 0],
       target_point_m: [-0.075, 0.030, 0.0], target_normal: [-1, 0, 0]}
    - {name: s5, mount_m: [-0.085, -0.030, 0.002], beam_dir: [1, 0, 0],
       target_point_m: [-0.075, -0.030, 0.0], target_normal: [-1, 0, 0]}
    - {name: s6, mount_m: [0.0, -0.085, 0.002], beam_dir: [0, 1, 0],
       target_point_m: [0.0, -0.075, 0.0], target_normal: [0, -1, 0]}
