"""Minimum-responsible-layer recovery (paper §III-C): typed failures and the L1/L2 policy."""

from anchor.recovery.failures import ATTRIBUTION as ATTRIBUTION
from anchor.recovery.failures import Attribution as Attribution
from anchor.recovery.failures import Failure as Failure
from anchor.recovery.failures import FailureKind as FailureKind
from anchor.recovery.failures import Layer as Layer
from anchor.recovery.failures import RecoveryLayer as RecoveryLayer
from anchor.recovery.failures import attribute as attribute
from anchor.recovery.policy import NoRecoveryPolicy as NoRecoveryPolicy
from anchor.recovery.policy import RecoveryConfig as RecoveryConfig
from anchor.recovery.policy import RecoveryDecision as RecoveryDecision
from anchor.recovery.policy import RecoveryPolicy as RecoveryPolicy
from anchor.recovery.policy import TerminationCause as TerminationCause

__all__ = [
    "ATTRIBUTION",
    "Attribution",
    "Failure",
    "FailureKind",
    "Layer",
    "NoRecoveryPolicy",
    "RecoveryConfig",
    "RecoveryDecision",
    "RecoveryLayer",
    "RecoveryPolicy",
    "TerminationCause",
    "attribute",
]
