"""The planner backends, one module or package each.

`services.planner.registry` names them and imports each only when it is chosen.
"""
