"""The particle files of a run: floe_states messages written as .vtp frames and a .pvd
collection, read back exactly."""

import numpy as np

from floejam.orchestrator import particles
from floejam.protocol import SCHEMA

FIELDS = [f.name for f in SCHEMA.kind("floe_states").fields]


def states(n: int, seed: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    s = {k: rng.normal(size=n) for k in FIELDS}
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1)[:, None]
    for d, c in enumerate("wxyz"):
        s[f"orientation_{c}"] = q[:, d]
    s["floe_id"] = np.arange(3.0, 3.0 + n)
    s["pier_contact"] = rng.integers(0, 3, n).astype(float)
    return s


def test_frames_are_written_read_back_exactly_and_listed(tmp_path):
    series = particles.ParticleSeries(tmp_path / "design_a")
    a, b = states(7, 1), states(5, 2)
    assert series.write(9, 10.0, a)
    assert not series.write(10, 11.0, {k: np.zeros(0) for k in FIELDS})   # between frames
    assert series.write(19, 20.0, b)
    rows = particles.read_pvd(tmp_path / "design_a" / "particles.pvd")
    assert [t for t, _ in rows] == [10.0, 20.0]
    assert [p.name for _, p in rows] == ["frame_000009.vtp", "frame_000019.vtp"]
    got = particles.read_vtp(rows[0][1])
    assert np.array_equal(got["position"], np.c_[a["x_m"], a["y_m"], a["z_m"]])
    assert np.array_equal(got["floe_id"], a["floe_id"])       # ids in double precision
    single = lambda v: np.asarray(v, dtype=np.float32).astype(float)    # noqa: E731
    for k in ("radius_m", "volume_m3", "station_m", "pier_contact"):
        assert np.array_equal(got[k], single(a[k])), k
    assert np.array_equal(got["drag_force_N"],
                          single(np.c_[[a[f"drag_force_{c}_N"] for c in "xyz"]].T))
    assert np.array_equal(got["upstream_contact_force_N"],
                          single(np.c_[[a[f"upstream_contact_force_{c}_N"] for c in "xyz"]].T))
    assert np.allclose(np.linalg.norm(got["axis"], axis=1), 1.0, rtol=0, atol=1e-6)
    assert np.array_equal(got["connectivity"], np.arange(7))
    assert particles.read_vtp(rows[1][1])["position"].shape == (5, 3)


def test_the_axis_is_the_body_z_axis_turned_by_the_quaternion():
    half = np.pi / 8                      # a quarter turn about x: body z goes to -y
    q = np.array([[1.0, 0.0, 0.0, 0.0], [np.cos(half * 2), np.sin(half * 2), 0.0, 0.0]])
    assert np.allclose(particles.axis_of(q), [[0, 0, 1], [0, -1, 0]], atol=1e-15)
