"""Self- and table-collision checking on Baxter's URDF collision geometry (coal)."""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from hal.sim.baxter_model import load_collision_model, remove_disabled_pairs

FloatArray = NDArray[np.float64]

#: the broad phase of :meth:`CollisionChecker.in_collision`
BROAD_PHASE = pin.BroadPhaseManager_NaiveCollisionManager


def _pair_indices(geom: pin.GeometryModel) -> list[tuple[int, int]]:
    """The collision pairs as index tuples (the bound vector's items are views into it:
    removing pairs while holding them would skip some)."""
    return [(pair.first, pair.second) for pair in geom.collisionPairs]


class CollisionChecker:
    """Checks a full configuration of Baxter for collisions between the arms, the torso,
    the head, the pedestal and the table.

    Pairs come from every geometry pair of the URDF, minus those the package's SRDF
    disables (adjacent links), minus pairs fixed to the same body (they can never change),
    plus each arm link against the table box.

    Args:
        model: Baxter's Pinocchio model.
        table_pose: (4, 4) pose of the table top's centre in the base frame, or None.
        table_size: (3,) size of the table box in m (its top face is at the pose).
    """

    def __init__(
        self,
        model: pin.Model,
        table_pose: FloatArray | None = None,
        table_size: tuple[float, float, float] = (0.8, 1.4, 0.05),
    ) -> None:
        self.model = model
        geom = load_collision_model(model)
        if table_pose is not None:
            placement = np.array(table_pose, dtype=float)
            placement[:3, 3] -= placement[:3, 2] * table_size[2] / 2.0
            geom.addGeometryObject(
                pin.GeometryObject("table", 0, pin.SE3(placement), coal.Box(*table_size))
            )
        geom.addAllCollisionPairs()
        remove_disabled_pairs(model, geom)
        # pairs on the same joint never move relative to each other
        for i, j in _pair_indices(geom):
            first, second = geom.geometryObjects[i], geom.geometryObjects[j]
            same_body = first.parentJoint == second.parentJoint
            # pairs among the torso, head and pedestal (joints 0 and head_pan) are static
            # relative to the arms' concerns: the head pan is never commanded here.
            static = {first.parentJoint, second.parentJoint} <= {0, 1}
            if same_body or static:
                geom.removeCollisionPair(pin.CollisionPair(i, j))
        self.geom = geom
        self.data = model.createData()
        self.geom_data = pin.GeometryData(geom)
        self.names = [g.name for g in geom.geometryObjects]
        # Broad phase in front of the narrow phase: only pairs whose bounding boxes overlap
        # reach coal's exact test; the active pairs above still filter what counts. Same
        # answers as the pair-by-pair loop. Of coal's managers the naive one (every pair
        # of the 42 boxes, nothing to rebuild when they move) is the fastest here: about
        # 8 us on the pour job's configurations, where the dynamic AABB tree (updated each
        # step) takes 15 and the pair-by-pair loop 105 (benchmarks/hal_step.py).
        self._broad_data = model.createData()
        self._broad_geom_data = pin.GeometryData(geom)
        self._broad = BROAD_PHASE(model, geom, self._broad_geom_data)

    @property
    def n_pairs(self) -> int:
        """Number of geometry pairs checked."""
        return len(self.geom.collisionPairs)

    def in_collision(self, q: FloatArray) -> bool:
        """Whether configuration ``q`` (the model's full nq vector) collides anywhere."""
        return bool(pin.computeCollisions(self.model, self._broad_data, self._broad, q, True))

    def in_collision_pairwise(self, q: FloatArray) -> bool:
        """:meth:`in_collision` by testing every pair in turn (no broad phase)."""
        return bool(
            pin.computeCollisions(self.model, self.data, self.geom, self.geom_data, q, True)
        )

    def colliding_pairs(self, q: FloatArray) -> list[tuple[str, str]]:
        """All colliding geometry pairs at ``q``, by geometry name."""
        pin.computeCollisions(self.model, self.data, self.geom, self.geom_data, q, False)
        out = []
        for k, result in enumerate(self.geom_data.collisionResults):
            if result.isCollision():
                pair = self.geom.collisionPairs[k]
                out.append((self.names[pair.first], self.names[pair.second]))
        return out
