"""CA3P contact-aware planar push planner (and CA3P-s, RRTc), plan validator, benchmark and the /plan service node."""
