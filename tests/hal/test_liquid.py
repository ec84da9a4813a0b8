"""The liquid model: critical tilt, outflow, sloshing, where the stream lands, conservation."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad
from scipy.spatial.transform import Rotation

from hal.exceptions import HalError, UnknownNameError
from hal.sim.liquid import LiquidModel, LiquidParams, Vessel
from hal.sim.vessel_geometry import critical_tilt, critical_volume

DT = 0.01
#: the source of most scenarios: 100 ml in a 3 cm x 10 cm cylinder (critical tilt 66 deg)
R_SRC, H_SRC, V_SRC = 0.03, 0.10, 100.0


def _tilted(theta: float, centre) -> np.ndarray:
    """Pose turned ``theta`` rad about the world x axis: the axis tips toward +y."""
    c, s = math.cos(theta), math.sin(theta)
    T = np.eye(4)
    T[:3, :3] = [[1.0, 0.0, 0.0], [0.0, c, s], [0.0, -s, c]]
    T[:3, 3] = centre
    return T


def _about(theta: float, pivot, along: float) -> np.ndarray:
    """Pose turned ``theta`` about a point ``along`` m up the axis from the centre, held at
    ``pivot`` (a gripper holding the vessel above its middle)."""
    T = _tilted(theta, (0.0, 0.0, 0.0))
    T[:3, 3] = np.asarray(pivot, dtype=float) - along * T[:3, 2]
    return T


def _lip(pose: np.ndarray, radius: float, height: float) -> np.ndarray:
    """The lowest point of the rim of an upright-frame cylinder at ``pose`` (tilted about x)."""
    a = pose[:3, 2]
    down = np.array([0.0, 0.0, -1.0])
    d = down - (down @ a) * a
    return pose[:3, 3] + a * height / 2 + radius * d / np.linalg.norm(d)


def _upright(position) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = position
    return T


def _smooth(k: int, duration: float) -> float:
    """Minimum-jerk 0 -> 1 over ``duration`` s at step ``k``."""
    s = min(k * DT / duration, 1.0)
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def _pour(
    duration: float,
    end: float,
    receiver_shift=(0.0, 0.01, 0.0),
    receiver_tilt: float = 0.0,
    receiver: Vessel | None = None,
    along: float = 0.03,
    steps: int = 700,
    shake: float = 0.0,
) -> LiquidModel:
    """The source tilted to ``end`` rad in ``duration`` s about a point 3 cm up its axis and
    held; the receiver's rim 5 cm below where the lip ends, moved by ``receiver_shift``.
    ``shake``: amplitude in m of a 7 Hz shake of the source's position."""
    pivot = np.array([0.0, 0.0, 0.3])
    receiver = receiver or Vessel("dst", 0.03, 0.08, 200.0, 0.0)
    lip = _lip(_about(end, pivot, along), R_SRC, H_SRC)
    G = _tilted(receiver_tilt, (0.0, 0.0, 0.0))
    G[:3, 3] = lip + receiver_shift - G[:3, 2] * receiver.height / 2 - [0.0, 0.0, 0.05]
    model = LiquidModel([Vessel("src", R_SRC, H_SRC, 150.0, V_SRC), receiver])
    for k in range(steps):
        src = _about(end * _smooth(k, duration), pivot, along)
        src[0, 3] += shake * math.sin(2 * math.pi * 7.0 * k * DT)
        model.update(DT, {"src": src, "dst": G})
    return model


def _wedge_volume_ml(radius: float, height: float, tilt: float) -> float:
    """Liquid below the plane through the lowest rim point at ``tilt``, by quadrature over
    the cross-section (independent of the closed form)."""
    t = math.tan(tilt)

    def column(x: float) -> float:
        return 2 * math.sqrt(radius**2 - x * x) * max(0.0, height + (x - radius) * t)

    edge = radius - height / t  # where the surface meets the bottom
    value, _ = quad(column, -radius, radius, points=[edge], epsabs=0.0, epsrel=1e-12, limit=400)
    return value * 1e6


# -- geometry of the critical tilt ----------------------------------------------------------
@pytest.mark.parametrize("volume", [250.0, 200.0, 100.0, 20.0, 1.0])
def test_critical_volume_is_the_liquid_below_the_plane_through_the_lip(volume: float) -> None:
    r, H = 0.035, 0.22  # the pour job's bottle: every fill here is the wedge regime
    tilt = critical_tilt(r, H, volume)
    assert critical_volume(r, H, tilt) == pytest.approx(volume, rel=1e-9)
    assert _wedge_volume_ml(r, H, tilt) == pytest.approx(volume, rel=1e-6)


@pytest.mark.parametrize("fill", [0.5, 0.6, 0.9, 0.999])
def test_above_half_full_the_critical_tilt_is_atan_of_the_free_height_over_the_radius(
    fill: float,
) -> None:
    r, H = 0.045, 0.10
    volume = fill * math.pi * r * r * H * 1e6
    assert critical_tilt(r, H, volume) == pytest.approx(math.atan((1 - fill) * H / r), abs=1e-12)
    assert _wedge_volume_ml(r, H, critical_tilt(r, H, volume)) == pytest.approx(volume, rel=1e-6)


def test_a_full_vessel_pours_at_a_small_tilt_an_almost_empty_one_near_ninety_degrees() -> None:
    r, H = 0.045, 0.10
    full = math.pi * r * r * H * 1e6
    tilts = [critical_tilt(r, H, f * full) for f in (1.0, 0.95, 0.5, 0.2, 0.01)]
    assert tilts == sorted(tilts)
    assert tilts[0] == pytest.approx(0.0, abs=1e-9)
    assert math.degrees(tilts[1]) < 7.0
    assert math.degrees(tilts[-1]) > 85.0


@pytest.mark.parametrize("volume", [300.0, 200.0, 50.0, 0.5])
def test_the_models_critical_tilt_follows_the_formula_as_the_content_changes(
    volume: float,
) -> None:
    model = LiquidModel([Vessel("glass", 0.045, 0.10, 300.0, volume)])
    assert model.critical_tilt("glass") == pytest.approx(
        critical_tilt(0.045, 0.10, volume), abs=2e-5
    )


# -- outflow -------------------------------------------------------------------------------
@pytest.mark.parametrize("volume", [150.0, 100.0, 30.0, 2.0])
def test_nothing_flows_below_the_critical_tilt_and_it_drains_to_it_above(volume: float) -> None:
    tilt = critical_tilt(R_SRC, H_SRC, volume)
    below = LiquidModel([Vessel("v", R_SRC, H_SRC, 150.0, volume)])
    for _ in range(300):
        below.update(DT, {"v": _tilted(tilt - math.radians(0.3), (0.0, 0.0, 0.0))})
        assert below.flow_rate("v") == 0.0
    assert below.volume("v") == volume and below.spilled_ml == 0.0

    above = LiquidModel([Vessel("v", R_SRC, H_SRC, 150.0, volume)])
    past = min(tilt + math.radians(3.0), 0.5 * math.pi - 1e-3)
    held = critical_volume(R_SRC, H_SRC, past)
    volumes = []
    for _ in range(3000):
        above.update(DT, {"v": _tilted(past, (0.0, 0.0, 0.0))})
        volumes.append(above.volume("v"))
    assert volumes[0] < volume and above.flow_rate("v") >= 0.0
    assert all(b <= a for a, b in itertools.pairwise(volumes))
    assert min(volumes) >= held - 1e-9  # never below what the vessel holds at that tilt
    assert volumes[-1] - held < 0.2 * (volume - held)  # most of the excess has gone


def test_flow_rate_is_what_left_in_the_last_step() -> None:
    model = LiquidModel([Vessel("v", R_SRC, H_SRC, 150.0, V_SRC)])
    before = model.volume("v")
    model.update(DT, {"v": _tilted(math.radians(80.0), (0.0, 0.0, 0.0))})
    assert model.flow_rate("v") > 0.0
    assert model.flow_rate("v") * DT == pytest.approx(before - model.volume("v"), rel=1e-12)


# -- where the stream lands ----------------------------------------------------------------
def test_a_centred_pour_is_caught_an_off_centre_one_partly_and_a_far_one_not() -> None:
    end = critical_tilt(R_SRC, H_SRC, V_SRC) + math.radians(6.0)
    caught = {}
    for dx in (0.0, 0.024, 0.027, 0.030, 0.033, 0.036, 0.2):
        model = _pour(3.0, end, receiver_shift=(dx, 0.01, 0.0))
        poured = V_SRC - model.volume("src")
        assert poured > 20.0
        caught[dx] = model.received("dst") / poured
        assert model.spilled_ml == pytest.approx(poured - model.received("dst"), abs=1e-9)
    assert caught[0.0] > 0.999
    partial = [caught[dx] for dx in (0.024, 0.027, 0.030, 0.033, 0.036)]
    assert all(b < a for a, b in itertools.pairwise(partial))  # smooth: less and less
    assert sum(0.02 < f < 0.98 for f in partial) >= 3
    assert caught[0.2] == 0.0


def test_a_receiver_tipped_over_catches_nothing() -> None:
    end = critical_tilt(R_SRC, H_SRC, V_SRC) + math.radians(6.0)
    slightly = _pour(3.0, end, receiver_tilt=math.radians(20.0))
    tipped = _pour(3.0, end, receiver_tilt=math.radians(35.0))
    assert slightly.received("dst") > 0.99 * (V_SRC - slightly.volume("src"))
    assert V_SRC - tipped.volume("src") > 20.0
    assert tipped.received("dst") == 0.0 and tipped.volume("dst") == 0.0
    assert tipped.spilled_ml == pytest.approx(V_SRC - tipped.volume("src"), rel=1e-12)


def test_the_overflow_of_a_full_receiver_is_spilled() -> None:
    small = Vessel("dst", 0.03, 0.08, 40.0, 35.0)
    model = _pour(3.0, math.radians(100.0), receiver_shift=(0.0, 0.02, 0.0), receiver=small)
    assert model.volume("src") == 0.0
    assert model.volume("dst") == 40.0
    assert model.received("dst") == pytest.approx(5.0, abs=1e-9)
    assert model.spilled_ml == pytest.approx(V_SRC - 5.0, abs=1e-9)


def test_received_counts_only_liquid_from_other_vessels() -> None:
    model = _pour(3.0, math.radians(80.0), receiver=Vessel("dst", 0.03, 0.08, 200.0, 50.0))
    assert model.received("dst") == pytest.approx(model.volume("dst") - 50.0, abs=1e-9)
    assert model.received("src") == 0.0
    assert model.initial_ml == 150.0


def test_a_vessel_pours_into_any_other_and_the_higher_rim_catches_first() -> None:
    pose = _tilted(math.radians(85.0), (0.0, 0.0, 0.3))
    lip = _lip(pose, R_SRC, H_SRC)
    vessels = [
        Vessel("cup", 0.05, 0.06, 100.0, 0.0),
        Vessel("bowl", 0.12, 0.05, 500.0, 0.0),
        Vessel("jug", R_SRC, H_SRC, 150.0, V_SRC),
    ]
    poses = {  # the cup stands in the bowl, right under the stream
        "cup": _upright(lip + [0.0, 0.02, -0.1]),
        "bowl": _upright(lip + [0.0, 0.02, -0.2]),
        "jug": pose,
    }
    model = LiquidModel(vessels)
    for _ in range(500):
        model.update(DT, poses)
    assert model.received("cup") > 0.99 * (V_SRC - model.volume("jug"))
    assert model.received("bowl") == pytest.approx(0.0, abs=1e-6)


# -- sloshing and shaking ------------------------------------------------------------------
def test_a_faster_tilt_to_the_same_angle_spills_more() -> None:
    slow = _pour(3.0, math.radians(90.0))
    fast = _pour(0.5, math.radians(90.0))
    assert V_SRC - slow.volume("src") > 99.0 and V_SRC - fast.volume("src") > 99.0
    assert slow.spilled_ml < 0.5
    assert fast.spilled_ml > slow.spilled_ml + 5.0


def test_a_sudden_stop_just_short_of_the_critical_tilt_sends_a_surge_over_the_lip() -> None:
    short = critical_tilt(R_SRC, H_SRC, V_SRC) - math.radians(3.0)
    slow = _pour(3.0, short)
    fast = _pour(0.3, short)
    assert slow.volume("src") == V_SRC
    assert V_SRC - fast.volume("src") > 5.0


def test_a_shaken_pour_spills_more_than_a_steady_one() -> None:
    spilled = [_pour(3.0, math.radians(90.0), shake=a).spilled_ml for a in (0.0, 0.001, 0.003)]
    assert spilled == sorted(spilled)
    assert spilled[0] < 0.05
    assert spilled[2] > spilled[0] + 1.0


# -- conservation --------------------------------------------------------------------------
@st.composite
def _scenes(draw: st.DrawFn) -> tuple[list[Vessel], list[tuple[float, dict[str, np.ndarray]]]]:
    """2-3 vessels stacked 12 cm apart (so the upper ones pour into the lower ones), each
    turning at random by its own amount per step and wandering a few cm, random steps."""
    vessels, turns = [], []
    for i in range(draw(st.integers(2, 3))):
        r = draw(st.floats(0.01, 0.08))
        h = draw(st.floats(0.04, 0.25))
        capacity = draw(st.floats(0.2, 1.0)) * math.pi * r * r * h * 1e6
        fill = draw(st.one_of(st.just(1.0), st.floats(0.0, 1.0)))
        vessels.append(Vessel(f"v{i}", r, h, capacity, fill * capacity))
        turns.append(draw(st.floats(0.0, 0.3)))  # rad per step
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    rotations = [Rotation.identity() for _ in vessels]
    places = [np.array([0.0, 0.0, 0.12 * i]) for i in range(len(vessels))]
    steps = []
    for _ in range(draw(st.integers(20, 120))):
        poses = {}
        for i, v in enumerate(vessels):
            rotations[i] = Rotation.from_rotvec(rng.normal(0.0, turns[i], 3)) * rotations[i]
            places[i] = places[i] + rng.normal(0.0, 0.005, 3)
            T = np.eye(4)
            T[:3, :3] = rotations[i].as_matrix()
            T[:3, 3] = places[i]
            poses[v.name] = T
        steps.append((float(rng.uniform(0.001, 0.05)), poses))
    return vessels, steps


@settings(derandomize=True, max_examples=60, deadline=None)
@given(_scenes())
def test_liquid_is_conserved_and_volumes_stay_within_capacity(scene) -> None:
    vessels, steps = scene
    model = LiquidModel(vessels)
    initial = sum(v.volume_ml for v in vessels)
    assert model.initial_ml == pytest.approx(initial, rel=1e-12)
    spilled = received = 0.0
    for dt, poses in steps:
        model.update(dt, poses)
        total = sum(model.volume(v.name) for v in vessels) + model.spilled_ml
        assert total == pytest.approx(initial, rel=1e-9, abs=1e-9)
        for v in vessels:
            assert 0.0 <= model.volume(v.name) <= v.capacity_ml
            assert model.flow_rate(v.name) >= 0.0
        assert model.spilled_ml >= spilled
        now = sum(model.received(v.name) for v in vessels)
        assert now >= received - 1e-12
        spilled, received = model.spilled_ml, now


# -- the world's read-only poses -----------------------------------------------------------
def _read_only(pose: np.ndarray) -> np.ndarray:
    pose = pose.copy()
    pose.flags.writeable = False
    return pose


def test_a_vessel_at_rest_on_the_same_read_only_pose_ends_as_if_computed_every_step() -> None:
    # the world's own arrays (trusted) let a vessel at rest skip its step: held tilted from
    # the first step (never swung) it pours at rest, the tipped receiver fills at rest until
    # it pours too; fresh copies make the model compute every vessel every step
    tilted = _read_only(_tilted(math.radians(80.0), (0.0, 0.0, 0.3)))
    upright = _read_only(_tilted(0.0, (0.0, 0.0, 0.3)))
    glass = _tilted(math.radians(20.0), (0.0, 0.0, 0.0))
    glass[:3, 3] = _lip(tilted, R_SRC, H_SRC) + [0.0, 0.02, -0.05] - glass[:3, 2] * 0.03
    glass = _read_only(glass)
    glass_upright = _read_only(_upright(glass[:3, 3]))
    # a jar at rest between its interpolated critical tilt and the exact one: past the
    # first, yet nothing leaves it
    jar = Vessel("jar", R_SRC, H_SRC, 150.0, 80.0)
    edge = 0.5 * (LiquidModel([jar]).critical_tilt("jar") + critical_tilt(R_SRC, H_SRC, 80.0))
    aside = _read_only(_tilted(edge, (0.5, 0.0, 0.0)))
    # a cup moved 1 cm at its second step and held: the stop kicks its liquid
    cup = Vessel("cup", R_SRC, H_SRC, 150.0, 50.0)
    cup_start = _read_only(_upright((-0.5, 0.0, 0.0)))
    cup_held = _read_only(_upright((-0.49, 0.0, 0.0)))
    vessels = [Vessel("src", R_SRC, H_SRC, 150.0, V_SRC), Vessel("dst", 0.04, 0.06, 300.0, 200.0)]
    world, fresh = LiquidModel([*vessels, jar, cup]), LiquidModel([*vessels, jar, cup])
    motion = [(tilted, glass)] * 150 + [(upright, glass)] * 50 + [(tilted, glass)] * 100
    motion += [(upright, glass_upright)] * 100  # at the end nothing flows
    dst_poured = 0.0
    for k, (src, dst) in enumerate(motion):
        before = {n: (world.volume(n), world.received(n)) for n in ("src", "dst", "jar", "cup")}
        poses = {"src": src, "dst": dst, "jar": aside, "cup": cup_held if k else cup_start}
        world.update(DT, poses, trusted=True)
        fresh.update(DT, {name: pose.copy() for name, pose in poses.items()})
        if k % 40 == 0:  # a refresh between steps
            assert world.critical_tilt("src") == fresh.critical_tilt("src")
        for name in poses:
            assert world.volume(name) == fresh.volume(name)
            assert world.received(name) == fresh.received(name)
            assert world.flow_rate(name) == fresh.flow_rate(name)
            assert world.tilt(name) == fresh.tilt(name)
            left = before[name][0] - world.volume(name) + world.received(name) - before[name][1]
            assert world.flow_rate(name) * DT == pytest.approx(left, abs=1e-12)
        dst_poured = max(dst_poured, world.flow_rate("dst"))
    assert world.flow_rate("dst") == 0.0
    assert world.spilled_ml == fresh.spilled_ml
    assert 20.0 < world.received("dst") < V_SRC and world.spilled_ml > 1.0
    assert dst_poured > 0.0  # the receiver filled past what it holds at 20 deg (228 ml)
    assert world.tilt("cup") > 0.0


# -- bad input -----------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"volume_ml": -1.0}, r"vessel 'cup': volume_ml must be between 0 and capacity_ml"),
        ({"volume_ml": 120.0}, r"vessel 'cup': volume_ml .* \(100.0\), got 120.0"),
        ({"volume_ml": math.nan}, r"vessel 'cup': volume_ml .* got nan"),
        ({"radius": 0.0}, r"vessel 'cup': radius must be a positive finite number, got 0.0"),
        ({"height": -0.1}, r"vessel 'cup': height must be a positive finite number, got -0.1"),
        ({"capacity_ml": 0.0}, r"vessel 'cup': capacity_ml must be a positive finite number"),
        ({"capacity_ml": 1000.0}, r"vessel 'cup': capacity_ml 1000.0 is more than its cylinder"),
    ],
)
def test_an_impossible_vessel_is_refused_with_its_name(kwargs, message: str) -> None:
    fields = {"radius": 0.04, "height": 0.1, "capacity_ml": 100.0, "volume_ml": 10.0} | kwargs
    with pytest.raises(HalError, match=message):
        Vessel("cup", **fields)


def test_a_vessel_changed_after_construction_is_refused_by_the_model() -> None:
    cup = Vessel("cup", 0.04, 0.1, 100.0, 10.0)
    cup.volume_ml = 150.0
    with pytest.raises(HalError, match=r"vessel 'cup': volume_ml .* got 150.0"):
        LiquidModel([cup])


def test_duplicate_names_unknown_names_and_bad_updates_are_refused() -> None:
    cup = Vessel("cup", 0.04, 0.1, 100.0, 10.0)
    with pytest.raises(HalError, match="duplicate vessel name 'cup'"):
        LiquidModel([cup, Vessel("cup", 0.03, 0.1, 100.0, 0.0)])
    model = LiquidModel([cup, Vessel("mug", 0.04, 0.1, 100.0, 0.0)])
    with pytest.raises(UnknownNameError, match="unknown vessel 'cap'; valid vessels: cup, mug"):
        model.volume("cap")
    poses = {"cup": np.eye(4), "mug": np.eye(4)}
    with pytest.raises(HalError, match="dt must be a positive finite number of seconds, got 0"):
        model.update(0.0, poses)
    with pytest.raises(HalError, match="no pose for vessel 'mug'"):
        model.update(DT, {"cup": np.eye(4)})
    with pytest.raises(HalError, match=r"pose of vessel 'mug': expected a \(4, 4\) array"):
        model.update(DT, {"cup": np.eye(4), "mug": np.zeros(7)})
    bad = np.eye(4)
    bad[0, 3] = math.nan
    with pytest.raises(HalError, match="pose of vessel 'cup' is not finite"):
        model.update(DT, {"cup": bad, "mug": np.eye(4)})


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"fan": -0.1}, r"LiquidParams.fan must be finite, non-negative; got -0.1"),
        ({"gravity": 0.0}, r"LiquidParams.gravity must be finite, positive; got 0.0"),
        ({"max_slosh_deg": 95.0}, r"max_slosh_deg must be finite, positive and at most 90"),
        ({"shake": math.inf}, r"LiquidParams.shake must be finite, non-negative; got inf"),
    ],
)
def test_impossible_constants_are_refused(kwargs, message: str) -> None:
    with pytest.raises(HalError, match=message):
        LiquidParams(**kwargs)
