"""A 3-D view of an episode in the rerun viewer (extra ``viz``); see :mod:`anchor.viz.rerun_logger`."""

from anchor.viz.rerun_logger import RerunLogger as RerunLogger

__all__ = ["RerunLogger"]
