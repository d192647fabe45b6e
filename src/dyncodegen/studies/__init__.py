"""Studies built on the library: operation-count reports, benchmarks against peers, the chapter's
verification experiment, the lagged-loop study, and what they share: the verification scenario
(``scenario``), the trajectories (``trajectory``) and random states (``sampling``). The library
never imports from here."""
