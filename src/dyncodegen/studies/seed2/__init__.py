"""The second seed's experiments (Habumuremyi et al. 2008; issue 14): its method (differentiation, one
ANFIS per joint, the extraction of A and H) and ours (the regressor) on the two-link arm and the
pantograph leg, with our C as the simulator and the ground truth (``experiments``), written out as
figures, CSV and a markdown summary (``report``) by ``dyncodegen seed2``."""
