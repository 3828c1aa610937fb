"""OSQP model predictive pushing controller: executes CA3P plans, switches faces, replans."""
