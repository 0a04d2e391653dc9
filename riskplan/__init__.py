"""riskplan: risk-bounded trajectory optimization by exact moment propagation.

The pipeline runs one way: ``spec`` (load and validate a problem file) ->
``compile`` (exact moment system, plain data) -> ``nlp`` (CasADi transcription) ->
``solve`` (IPOPT) -> ``verify`` (Monte Carlo) -> ``report`` (JSON, CSV, plots).
"""

__version__ = "0.1.0"
