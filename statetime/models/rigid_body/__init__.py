"""The physics every solver shares: frames and attitude (:mod:`.frames`), the aerodynamic laws
(:mod:`.aero`), the despun equations of motion (:mod:`.dynamics`), the pulse jumps
(:mod:`.pulses`) and the closed forms (:mod:`.torque_free`, :mod:`.analytic`)."""
