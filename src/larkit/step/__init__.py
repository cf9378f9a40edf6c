"""The motion step (Algorithm 1 of the paper) as a package of small parts.

- :mod:`.driver`: :func:`next_config`, the step itself;
- :mod:`.types`: its options (:class:`StepOptions`) and result (:class:`StepResult`);
- :mod:`.structure`: per-graph cached sparsity patterns;
- :mod:`.local`: re-evaluation of the candidate constraint rows at trial points;
- :mod:`.certify`: the straight-line motion certified between steps;
- :mod:`.sigma`: the smallest singular value of H and its gradient.
"""

from .driver import next_config
from .types import FactorCache, StepOptions, StepResult

__all__ = ["FactorCache", "StepOptions", "StepResult", "next_config"]
