"""leglab.systems.sensors: measurements from a MultibodyPlant's output ports (noise added separately).

- FloatingBaseSensor (floating_base): body position p_WB and quaternion q_WB of a floating body.
- JointStateSensor (joint_state): positions and velocities of a list of joints.
- FootContactSensor (foot_contact): normal contact force on each foot body, from the contact results.
- SensorNoiseConfig (noise_config): per-sensor Gaussian standard deviations, with units.
IMUs are Drake's own ``pydrake.systems.sensors.Accelerometer`` and ``Gyroscope`` (wired in the diagram).
"""
