"""statics: continuum equilibria of creased annuli (SI section 4) and the planar elastica (SI section 6).

Collocation (``statics.collocation``) of the Kirchhoff BVP (``statics.rod``: S4, S7, S8) or the elastica
(``statics.elastica``: S12–S14), pseudo-arclength continuation with fold and branch-point detection and
branch switching (``statics.continuation``), the conjugate-point test (``statics.stability``: S9–S11),
the paper's route to the folded and inverted states (``statics.route``), the state cache used by the
dynamics (``statics.cache.equilibrium_state``) and the command ``dersim statics``
(``statics.cli.run_statics``). The DER Hessian bridge lives above both engines in
``studies.discrete_stability``. See docs/statics.md.
"""

from statics.cache import equilibrium_state, static_solution
from statics.cli import run_statics
from statics.collocation import Collocation, Mesh, graded_mesh
from statics.continuation import Branch, Continuer, Point, Settings, label_violations
from statics.elastica import Elastica, ElasticaSpec, euler_load
from statics.rod import ClosedRod
from statics.route import MeshSettings, RodStatics, paper_route
from statics.stability import conjugate_point_test

__all__ = ["Branch", "ClosedRod", "Collocation", "Continuer", "Elastica", "ElasticaSpec", "Mesh",
           "MeshSettings", "Point", "RodStatics", "Settings", "conjugate_point_test", "equilibrium_state",
           "euler_load", "graded_mesh", "label_violations", "paper_route", "run_statics", "static_solution"]
