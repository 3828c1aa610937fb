"""Building blocks of the independent plan validator (``ca3p_planner.validator``).

``geometry`` (own polygon and disc geometry), ``lcp_exact`` (Lemke pivoting and complementary-basis
enumeration), ``model`` (own implementation of docs/step_model.md, full two-way), ``checks`` (the rules).
Nothing here imports any other part of ``ca3p_planner``.
"""
