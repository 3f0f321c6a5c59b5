"""Running a solver: the work budget and watchdog (:mod:`.budget`), the resource estimate
(:mod:`.resources`), owned output folders (:mod:`.outputs`), provenance (:mod:`.runinfo`),
the MPI world (:mod:`.parallel`), worker processes (:mod:`.workers`) and entry-point plugins
(:mod:`.plugins`)."""
