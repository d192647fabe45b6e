"""Studies built on the library: operation-count reports, benchmarks against peers, the chapter's
verification experiment, the lagged-loop study and the trajectories they share. The library never
imports from here."""
