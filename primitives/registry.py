"""The primitives by name: ``make_primitive(name, **kwargs)`` builds one from plain arguments."""
from __future__ import annotations

from typing import Any

from knowexec.primitives.base import Primitive
from knowexec.primitives.bulb_turn import BulbTurn
from knowexec.primitives.ds_motion import CDSMotion
from knowexec.primitives.grasp import HandMove, HFTSGrasp
from knowexec.primitives.grasp_adaptation import GraspHold
from knowexec.primitives.object_impedance import ObjectImpedance
from knowexec.primitives.slide_force import CloseDrawer, OpenDrawer

PRIMITIVES: dict[str, type] = {
    OpenDrawer.name: OpenDrawer,
    CloseDrawer.name: CloseDrawer,
    CDSMotion.name: CDSMotion,
    HFTSGrasp.name: HFTSGrasp,
    HandMove.name: HandMove,
    ObjectImpedance.name: ObjectImpedance,
    GraspHold.name: GraspHold,
    BulbTurn.name: BulbTurn,
}


def make_primitive(name: str, **kwargs: Any) -> Primitive:
    """The primitive called ``name`` built with ``kwargs`` (ValueError if unknown)."""
    try:
        cls = PRIMITIVES[name]
    except KeyError:
        raise ValueError(f"unknown primitive {name!r}; known primitives: "
                         f"{', '.join(sorted(PRIMITIVES))}") from None
    return cls(**kwargs)
