# Nominal two-flywheel rig (see docs/flywheel_rig.md for the reasons behind each value).
# Read by flexarm_plants.flywheel_rig.FlywheelRigParams.from_yaml.
plant_simulator:
  ros__parameters:
    plant: flywheel_rig
    sample_time: 0.001              # s, 1 kHz control loop
    rig:
      inertia: [0.2, 0.08]          # kg m^2, flywheel side
      coupled: true                 # spring attached
      spring_stiffness: 25.0        # N/m
      pin_radius: 0.05              # m
      centre_distance: 0.3          # m
      rest_length: 0.15             # m, < d - 2r = 0.2 (always in tension)
      friction: true
      coulomb: [0.12, 0.06]         # N m
      static: [0.16, 0.08]          # N m, breakaway
      stribeck_velocity: [0.05, 0.05]   # rad/s
      viscous: [0.04, 0.02]         # N m s/rad
      friction_smoothing_velocity: 0.001  # rad/s
      torque_limit: [8.0, 5.0]      # N m, flywheel side
      no_load_speed: [2.5, 2.5]     # rad/s
      encoder_step: 3.1415926535897935e-05  # rad, pi * 1e-5 (repr of math.pi * 1e-5)
      tacho_noise_std: 0.001        # rad/s
      torque_filter_cutoff: 100.0   # Hz
      integration_substeps: 10
      seed: 0
