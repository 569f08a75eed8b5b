"""doie.Knownness against a NumPy brute force and against `doie knownness`."""

import numpy as np
import pytest

import doie
from conftest import read_csv, run_cli, write_csv

# Fixed scaling with factors of our choosing, so the reference knows them: state then
# action factors, the action ones multiplied by alpha.
FACTORS = [1.5, 0.5, 2.0, 0.25]
ALPHA = 3.0


def make(epsilon, d0=0.7, kernel="polynomial", min_points=0):
    return doie.Knownness(
        "pointmaze",
        settings={
            "explore.scaling": "fixed",
            "explore.bound_scale": FACTORS,
            "explore.alpha": ALPHA,
            "explore.doie.epsilon": epsilon,
            "explore.doie.d0": d0,
            "explore.doie.kernel": kernel,
            "explore.min_points": min_points,
        },
    )


def scale():
    f = np.array(FACTORS, dtype=np.float64)
    f[2:] *= ALPHA
    return f


def greedy_cover(points, eps):
    """The epsilon-cover in insertion order: a point joins when it is farther than eps
    (scaled) from every point kept."""
    kept = []
    for p in points * scale():
        if not kept or np.min(np.linalg.norm(np.array(kept) - p, axis=1)) > eps:
            kept.append(p)
    return np.array(kept) / scale()


def brute(cover, queries, eps, d0, kernel):
    d = np.linalg.norm((queries * scale())[:, None, :] - (cover * scale())[None, :, :], axis=2)
    dist = np.maximum(d.min(axis=1) - eps, 0.0)
    u = dist / d0
    k = {"polynomial": 1 / (1 + u * u), "exponential": np.exp(-u), "normal": np.exp(-u * u)}[kernel]
    return dist, k


def data(n, seed):
    rng = np.random.default_rng(seed)
    s = rng.uniform([0, 0], [10, 10], (n, 2))
    a = rng.uniform(-1, 1, (n, 2))
    return s, a


@pytest.mark.parametrize("eps,kernel", [(0.0, "polynomial"), (0.8, "polynomial"), (0.5, "exponential"), (0.3, "normal")])
def test_matches_numpy_brute_force(eps, kernel):
    s, a = data(400, 1)
    kn = make(eps, kernel=kernel)
    kn.observe(s[:250], a[:250])
    kn.observe(s[250:], a[250:])  # a second episode
    pts = np.hstack([s, a]).astype(np.float32).astype(np.float64)
    cover = greedy_cover(pts, eps)
    assert kn.covering_points == len(cover)
    np.testing.assert_allclose(kn.covering_set(), cover, rtol=0, atol=0)
    qs, qa = data(300, 2)
    q = np.hstack([qs, qa]).astype(np.float32).astype(np.float64)
    dist, k = brute(cover, q, eps, 0.7, kernel)
    np.testing.assert_allclose(kn.distances(qs, qa), dist, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(kn.knownness(qs, qa), k, rtol=1e-4, atol=1e-6)


def test_candidates_float32_and_float64_agree():
    s, a = data(200, 3)
    kn = make(0.2)
    kn.observe(s.astype(np.float32), a.astype(np.float32))
    qs, _ = data(20, 4)
    cand = np.random.default_rng(5).uniform(-1, 1, (20, 7, 2))
    k64 = kn.knownness(qs, cand)
    k32 = kn.knownness(qs.astype(np.float32), cand.astype(np.float32))
    assert k64.shape == (20, 7) and k64.dtype == np.float32
    np.testing.assert_array_equal(k64, k32)
    # Candidate j of state i is the query (s_i, a_ij).
    flat = kn.knownness(np.repeat(qs, 7, axis=0), cand.reshape(-1, 2))
    np.testing.assert_array_equal(flat.reshape(20, 7), k64)
    # A strided (non-contiguous) view gives the same values.
    wide = np.zeros((20, 4))
    wide[:, ::2] = qs
    np.testing.assert_array_equal(kn.knownness(wide[:, ::2], cand), k64)


def test_warm_up_gives_zero():
    s, a = data(5, 6)
    kn = make(0.0, min_points=10)
    kn.observe(s, a)
    assert kn.warming_up
    assert np.all(kn.knownness(s, a) == 0)
    assert np.all(kn.distances(s, a) == 0), "the distances ignore the warm-up"


def test_state_only_knownness_ignores_actions():
    kn = doie.Knownness("pointmaze", settings={"explore.doie.state_only_knownness": True, "explore.min_points": 0})
    assert (kn.obs_dim, kn.act_dim) == (2, 0)
    s, _ = data(50, 13)
    none = np.zeros((50, 0))
    kn.observe(s, none)
    assert np.all(kn.knownness(s, none) == 1), "every observed state is known"


def test_bad_input_is_refused_clearly():
    kn = make(0.0)
    s, a = data(10, 7)
    with pytest.raises(ValueError, match=r"actions has shape \[10, 3\]; expected \(n, 2\)"):
        kn.knownness(s, np.zeros((10, 3)))
    with pytest.raises(ValueError, match="states has 10 rows but actions has 9"):
        kn.observe(s, a[:9])
    with pytest.raises(ValueError, match="float32 or float64, got an array of dtype int64"):
        kn.knownness(s.astype(np.int64), a)
    with pytest.raises(ValueError, match="got a list"):
        kn.observe(s.tolist(), a)
    bad = s.copy()
    bad[4, 1] = np.nan
    with pytest.raises(ValueError, match="states holds NaN at row 4, column 1"):
        kn.observe(bad, a)
    with pytest.raises(ValueError, match=r"unknown setting 'explore.dd0' \(did you mean 'explore\.(doie\.)?d0'\?\)"):
        doie.Knownness("pointmaze", settings={"explore.dd0": 1.0})
    with pytest.raises(ValueError, match=r"explore\.(doie\.)?d0"):
        doie.Knownness("pointmaze", settings={"explore.doie.d0": -1.0})
    with pytest.raises(ValueError, match='"pointmase" is invalid: expected one of pointmaze'):
        doie.Knownness("pointmase")


def test_queries_let_other_threads_run():
    # The module is locked only inside a query's native call, which runs no Python
    # code: another thread can see it locked only if the call released the GIL.
    import threading

    rng = np.random.default_rng(14)
    kn = doie.Knownness("pointmaze", settings={"explore.doie.epsilon": 0.0, "explore.min_points": 0})
    kn.observe(rng.uniform(0, 10, (20_000, 2)), rng.uniform(-1, 1, (20_000, 2)))
    qs, qa = rng.uniform(0, 10, (256, 2)), rng.uniform(-1, 1, (256, 30, 2))
    worker = threading.Thread(target=lambda: [kn.knownness(qs, qa) for _ in range(200)])
    seen = False
    worker.start()
    while worker.is_alive() and not seen:
        seen = kn._busy
    worker.join()
    assert seen, "no query was seen in progress from another thread"


def test_save_load_round_trip(tmp_path):
    s, a = data(300, 8)
    kn = doie.Knownness("pointmaze", settings={"explore.scaling": "adaptive", "explore.doie.epsilon": 0.3})
    kn.observe(s, a)
    kn.save(tmp_path)
    back = doie.Knownness.load(tmp_path)
    qs, qa = data(50, 9)
    np.testing.assert_array_equal(back.knownness(qs, qa), kn.knownness(qs, qa))
    np.testing.assert_array_equal(back.covering_set(), kn.covering_set())
    with pytest.raises(OSError, match="knownness.json"):
        doie.Knownness.load(tmp_path / "missing")


def test_cli_saved_run_matches_doie_knownness(doie_bin, tmp_path):
    run_cli(doie_bin, "train", "--task", "pointmaze", "--method", "doie", "--seed", "3",
            "--episodes", "6", "--out", tmp_path / "runs", "--quiet",
            "--set", "replay.batch_size=16", "--set", "run.updates_per_episode=2",
            "--set", "agent.hidden=16", "--set", "explore.doie.epsilon=0.05")
    run = tmp_path / "runs" / "pointmaze" / "doie" / "seed3"
    kn = doie.Knownness.load(run)
    assert kn.covering_points > 10 and not kn.warming_up
    qs, qa = data(200, 10)
    qs, qa = qs.astype(np.float32), qa.astype(np.float32)
    write_csv(tmp_path / "q.csv", np.hstack([qs, qa]), header=["s0", "s1", "a0", "a1"])
    rows = read_csv(run_cli(doie_bin, "knownness", "--run", run, "--queries", tmp_path / "q.csv"))
    assert rows[0] == ["query", "distance", "knownness"]
    cli_d = np.array([float(r[1]) for r in rows[1:]], dtype=np.float32)
    cli_k = np.array([float(r[2]) for r in rows[1:]], dtype=np.float32)
    np.testing.assert_array_equal(kn.distances(qs, qa), cli_d)
    np.testing.assert_array_equal(kn.knownness(qs, qa), cli_k)


def test_python_saved_set_is_read_by_the_cli(doie_bin, tmp_path):
    s, a = data(300, 11)
    kn = doie.Knownness("pointmaze", settings={"explore.doie.epsilon": 0.2})
    kn.observe(s, a)
    kn.save(tmp_path / "run")
    qs, qa = data(40, 12)
    qs, qa = qs.astype(np.float32), qa.astype(np.float32)
    write_csv(tmp_path / "q.csv", np.hstack([qs, qa]))
    rows = read_csv(run_cli(doie_bin, "knownness", "--run", tmp_path / "run", "--queries", tmp_path / "q.csv"))
    np.testing.assert_array_equal(
        kn.knownness(qs, qa), np.array([float(r[2]) for r in rows[1:]], dtype=np.float32)
    )


def test_blend_matches_hand_worked_numbers():
    q = np.float32([4, 4, 30, 30])
    k = np.float32([1, 0.5, 0.2, 0.2])
    m = np.float32([10, 10, 10, 10])
    np.testing.assert_array_equal(doie.blend(q, k, m), np.float32([4, 7, 10, 10]))
    np.testing.assert_array_equal(doie.blend(q, k, m, clip=False), np.float32([4, 7, 14, 14]))


def test_blend_keeps_shapes_and_refuses_nan_and_other_shapes():
    q = np.float32([[1, 2, 3], [4, 5, 6]])
    out = doie.blend(q, np.ones_like(q), np.full_like(q, 10))
    assert out.shape == (2, 3)
    np.testing.assert_array_equal(out, q)
    with pytest.raises(ValueError, match="one shape"):
        doie.blend(q, np.ones((3, 2), np.float32), np.full_like(q, 10))
    bad = q.copy()
    bad[1, 2] = np.nan
    with pytest.raises(ValueError, match="q holds NaN at row 1, column 2"):
        doie.blend(bad, np.ones_like(q), np.full_like(q, 10))
