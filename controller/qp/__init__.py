"""QPs built from pieces and solved by one of several backends behind one interface."""

from controller.qp.backends import QpBackend, available_backends, make_backend
from controller.qp.problem import QpError, QpProblem, QpResult

__all__ = ["QpBackend", "QpError", "QpProblem", "QpResult", "available_backends", "make_backend"]
