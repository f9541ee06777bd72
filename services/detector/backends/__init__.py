"""The detector backends, one module or package each.

`services.detector.registry` names them and imports each only when it is chosen.
"""
