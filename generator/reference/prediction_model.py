"""What the mirrors call of the prediction model, as the C calls the generated model functions
(<name>_model.c): problem/model.py's Model has them. The mirrors take the model as an
argument, so that reference/ comes before problem/ (which builds it with CasADi)."""
from __future__ import annotations

from typing import Protocol

import casadi as ca


class PredictionModel(Protocol):
    sample_time: float
    rk4: ca.Function  # (x, u) -> x+, one sample with u held
    ctc_terms: ca.Function  # x -> (W, b): u = J W mu + b imposes eta_ddot = mu, (6)
    body_rates: ca.Function  # x -> omega = W eta_dot
