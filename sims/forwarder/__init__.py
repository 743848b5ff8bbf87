"""The Valmet 830-class forwarder in MuJoCo (thesis §5.2.3, §7.2): ``forwarder830-v1``,
and ``forwarder830-v2`` on the lean contact model (`model`, ``Forwarder830(lean=True)``).

`Forwarder830(**kwargs)` implements `sims.base.System` (its MuJoCo ``model`` and ``data``
through ``engine()``); `ForwarderGeometry` is the one source of the dimensions that the
model (`model`, `machine_mjcf`) and the spec (`spec`: joints and the `SlewingCrane` links
the study's kinematics read) are built from.
"""

from sims.forwarder.geometry import DEFAULT_GEOMETRY, ForwarderGeometry
from sims.forwarder.model import DEFAULT_LOGS, LogShape
from sims.forwarder.scenario import ForwarderScenario
from sims.forwarder.spec import NAME, make_spec
from sims.forwarder.system import Forwarder830

__all__ = [
    "DEFAULT_GEOMETRY",
    "DEFAULT_LOGS",
    "NAME",
    "Forwarder830",
    "ForwarderGeometry",
    "ForwarderScenario",
    "LogShape",
    "make_spec",
]
