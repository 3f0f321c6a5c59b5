"""The lightcraft's rigid body, the first model (:mod:`.model`: ``RigidBody``): its state layouts
(:mod:`.state`), the aerodynamic laws (:mod:`.aero`), the despun equations of motion (:mod:`.dynamics`),
the pulse jumps (:mod:`.pulses`), the closed forms (:mod:`.torque_free`, :mod:`.analytic`), its checks
of a state-time solution (:mod:`.checks`) and its named events (:mod:`.events`). Rotations and frames,
which every model and solver shares, are :mod:`statetime.models.frames`; its own state-time kernels are
:mod:`statetime.fem.rigid_body`."""
