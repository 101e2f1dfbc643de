"""design: Lemma 2's interconnected model, Theorem 1's LMIs and the CCL co-design (Sections 4-5).

Built on :mod:`etpc`'s model objects. Importing this package imports neither cvxpy nor the
solvers; :mod:`design.theorem1` and :mod:`design.ccl` import cvxpy when they are used.
"""

from .interconnection import (
                              DesignError,
                              InterconnectedModel,
                              interconnected_model,
                              lemma2_structure,
)

__all__ = ["DesignError", "InterconnectedModel", "interconnected_model", "lemma2_structure"]
