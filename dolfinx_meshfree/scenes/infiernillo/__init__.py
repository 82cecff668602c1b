"""The El Infiernillo dam under the 14 March 1979 earthquake (thesis §4.4): the scene.

A package along the data flow of a run: :mod:`.case` (parameters = ``--set`` keys, zones,
water, seismic input), :mod:`.construction` (staged gravity construction, start of the
laws), :mod:`.run` (one method from the mesh to the histories; the scene entry point) and
:mod:`.outputs` (metrics, spectra, CSV / PNG / XDMF, Tables 4.2 and 4.3); :mod:`.specs` holds
the units, ranges and meanings of the keys (``list infiernillo``). The story, with the
equations and the assumptions, is demos/demo_infiernillo.py; the measurements are in
docs/infiernillo.md.
"""

from dolfinx_meshfree.scenes.infiernillo.case import (
    G_STD,
    MESHFREE_DEFAULTS,
    NAME,
    REQUIRED_GROUPS,
    SUMMARY,
    THESIS_CPU,
    THESIS_T43,
    ZONES,
    Parameters,
    mesh,
    zone_laws,
    zone_of_points,
)
from dolfinx_meshfree.scenes.infiernillo.construction import (
    construct,
    initial_law_state,
    start_law,
    tension_points,
)
from dolfinx_meshfree.scenes.infiernillo.outputs import save_final_state, spectra, write_outputs
from dolfinx_meshfree.scenes.infiernillo.run import (
    discretise,
    histories,
    method_result,
    method_settings,
    monitors,
    run,
    run_method,
    seismic_problem,
    shake,
)
from dolfinx_meshfree.scenes.infiernillo.specs import PLAUSIBILITY, SPECS
from dolfinx_meshfree.scenes.infiernillo.specs import check as check_inputs

__all__ = [
    "G_STD",
    "MESHFREE_DEFAULTS",
    "NAME",
    "PLAUSIBILITY",
    "REQUIRED_GROUPS",
    "SPECS",
    "SUMMARY",
    "THESIS_CPU",
    "THESIS_T43",
    "ZONES",
    "Parameters",
    "check_inputs",
    "construct",
    "discretise",
    "histories",
    "initial_law_state",
    "mesh",
    "method_result",
    "method_settings",
    "monitors",
    "run",
    "run_method",
    "save_final_state",
    "seismic_problem",
    "shake",
    "spectra",
    "start_law",
    "tension_points",
    "write_outputs",
    "zone_laws",
    "zone_of_points",
]
