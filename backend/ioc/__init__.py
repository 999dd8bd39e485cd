"""Inverse optimal control from demonstrations (MaxEnt IRL): the baseline PbIRL is compared with."""

from backend.ioc.maxent import IocError, IocFit, cell_features, fit_ioc, report_weights, reward_map

__all__ = ["IocError", "IocFit", "cell_features", "fit_ioc", "report_weights", "reward_map"]
