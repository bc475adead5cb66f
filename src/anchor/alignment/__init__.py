"""Operability-aware base alignment (paper Sec. III-B.2, Eqs. 7-10).

``build_objective`` turns a target, an approach direction and an observed cloud into a batched
cost J over chassis poses; ``minimize_pso`` / ``ParticleSwarm`` is the generic swarm that
minimises it; ``BasePoseRefiner.refine`` runs the two-stage coarse-to-fine schedule (then, when the swarms
find no feasible pose, the 5 cm x 5 deg grid of the search region) and returns a
``RefinementResult``. Modules: ``cost`` (Eqs. 7-10), ``kernel`` (the fused swarm kernel),
``quadrics`` (its polynomial algebra), ``points`` (the obstacle point sets), ``region`` (the
reach annulus, its grid, the feasibility certificate), ``config``, ``pso``, ``refine``.
"""

from anchor.alignment.config import RefinerConfig as RefinerConfig
from anchor.alignment.config import StageConfig as StageConfig
from anchor.alignment.cost import TERM_NAMES as TERM_NAMES
from anchor.alignment.cost import CropRegion as CropRegion
from anchor.alignment.cost import Objective as Objective
from anchor.alignment.cost import PreparedCloud as PreparedCloud
from anchor.alignment.cost import build_objective as build_objective
from anchor.alignment.cost import prepare_cloud as prepare_cloud
from anchor.alignment.cost import softplus as softplus
from anchor.alignment.pso import ParticleSwarm as ParticleSwarm
from anchor.alignment.pso import PSOResult as PSOResult
from anchor.alignment.pso import StopReason as StopReason
from anchor.alignment.pso import minimize_pso as minimize_pso
from anchor.alignment.refine import BasePoseRefiner as BasePoseRefiner
from anchor.alignment.refine import FootprintOccupancy as FootprintOccupancy
from anchor.alignment.refine import GridSearch as GridSearch
from anchor.alignment.refine import RefinementResult as RefinementResult
from anchor.alignment.refine import RefinementStatus as RefinementStatus
from anchor.alignment.refine import StageResult as StageResult
from anchor.alignment.region import FeasibilityCertificate as FeasibilityCertificate
from anchor.alignment.region import ReachAnnulus as ReachAnnulus
from anchor.alignment.region import SectorReasons as SectorReasons
from anchor.alignment.region import grid_poses as grid_poses
from anchor.alignment.region import reach_annulus as reach_annulus

__all__ = [
    "TERM_NAMES",
    "BasePoseRefiner",
    "CropRegion",
    "FeasibilityCertificate",
    "FootprintOccupancy",
    "GridSearch",
    "Objective",
    "PSOResult",
    "ParticleSwarm",
    "PreparedCloud",
    "ReachAnnulus",
    "RefinementResult",
    "RefinementStatus",
    "RefinerConfig",
    "SectorReasons",
    "StageConfig",
    "StageResult",
    "StopReason",
    "build_objective",
    "grid_poses",
    "minimize_pso",
    "prepare_cloud",
    "reach_annulus",
    "softplus",
]
