"""The dual-spin spacecraft (a gyrostat): a platform and a rotor about an axis fixed in it, torque
impulses of its thrusters on the platform (:mod:`.model`)."""
