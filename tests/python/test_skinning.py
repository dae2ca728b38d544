"""dermis.skin against independent numpy LBS and DQS, streaming, buffers and bad input."""

import json

import numpy as np
import pytest

import dermis
from dermis.cli import main

J = 8


def rigid(rng, joints):
    """[J, 4, 4] float64 random rotations (via QR) and translations."""
    t = np.zeros((joints, 4, 4))
    for j in range(joints):
        q, r = np.linalg.qr(rng.normal(size=(3, 3)))
        q *= np.sign(np.diag(r))
        if np.linalg.det(q) < 0:
            q[:, 0] *= -1
        t[j, :3, :3] = q
        t[j, :3, 3] = rng.uniform(-1, 1, 3)
        t[j, 3, 3] = 1
    return t


@pytest.fixture(scope="module")
def mesh():
    rng = np.random.default_rng(7)
    n, k = 3000, 4
    v = rng.uniform(-1, 1, (n, 3)).astype(np.float32)
    nr = rng.normal(size=(n, 3))
    nr = (nr / np.linalg.norm(nr, axis=1, keepdims=True)).astype(np.float32)
    idx = rng.integers(0, J, (n, k)).astype(np.int32)
    w = rng.uniform(0.05, 1, (n, k))
    w = (w / w.sum(axis=1, keepdims=True)).astype(np.float32)
    return v, nr, idx, w, dermis.Weights(idx, w), rng


def ref_lbs(v, idx, w, t):
    """[n, 3] float64: Σ w_i (T_i v)."""
    vh = np.concatenate([v, np.ones((len(v), 1))], axis=1).astype(np.float64)
    per = np.einsum("nkij,nj->nki", t[idx], vh)[:, :, :3]
    return np.einsum("nk,nki->ni", w.astype(np.float64), per)


def quat_mul(a, b):
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack([aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz], -1)


def mat_to_quat(m):
    """Rotation matrix [3, 3] → quaternion xyzw (Shepperd's method via the largest diagonal)."""
    tr = np.trace(m)
    cands = [tr, m[0, 0], m[1, 1], m[2, 2]]
    i = int(np.argmax(cands))
    if i == 0:
        s = 2 * np.sqrt(1 + tr)
        return np.array([(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4])
    a, b, c = [(0, 1, 2), (1, 2, 0), (2, 0, 1)][i - 1]
    s = 2 * np.sqrt(1 + m[a, a] - m[b, b] - m[c, c])
    q = np.zeros(4)
    q[a], q[b], q[c], q[3] = s / 4, (m[b, a] + m[a, b]) / s, (m[c, a] + m[a, c]) / s, (m[c, b] - m[b, c]) / s
    return q


def ref_dqs(v, idx, w, t):
    """[n, 3] float64 DQS straight from the definition: σ = Σ s_i w_i σ_i, v' = σ̂ v σ̂̄*."""
    r = np.array([mat_to_quat(m[:3, :3]) for m in t])
    tq = np.concatenate([t[:, :3, 3], np.zeros((len(t), 1))], axis=1)
    d = 0.5 * quat_mul(tq, r)
    rr, dd = r[idx], d[idx]  # [n, K, 4]
    s = np.where(np.einsum("nkc,nc->nk", rr, rr[:, 0]) < 0, -1.0, 1.0) * w
    br, bd = np.einsum("nk,nkc->nc", s, rr), np.einsum("nk,nkc->nc", s, dd)
    norm = np.linalg.norm(br, axis=1, keepdims=True)
    br, bd = br / norm, bd / norm
    conj = br * np.array([-1, -1, -1, 1])
    rotated = quat_mul(quat_mul(br, np.concatenate([v, np.zeros((len(v), 1))], axis=1)), conj)[:, :3]
    trans = 2 * quat_mul(bd, conj)[:, :3]
    return rotated + trans


def test_lbs_and_dqs_match_independent_numpy(mesh):
    v, nr, idx, w, weights, rng = mesh
    t = np.stack([rigid(rng, J) for _ in range(3)])  # [F, J, 4, 4]
    lbs = dermis.skin(v, weights, t, method="lbs")
    dqs = dermis.skin(v, weights, t, method="dqs")
    assert lbs.shape == (3, len(v), 3) and lbs.dtype == np.float32
    for f in range(3):
        np.testing.assert_allclose(lbs[f], ref_lbs(v, idx, w, t[f]), atol=1e-5)
        np.testing.assert_allclose(dqs[f], ref_dqs(v, idx, w, t[f]), atol=1e-5)
    # One frame as [J, 4, 4] gives [n, 3].
    assert dermis.skin(v, weights, t[0]).shape == (len(v), 3)


def test_lbs_normals_are_inverse_transpose(mesh):
    v, nr, idx, w, weights, rng = mesh
    t = rigid(rng, J)
    t[:, :3, :3] *= rng.uniform(0.5, 2.0, (J, 1, 3))  # non-uniform scale
    pos, nrm = dermis.skin(v, weights, t, normals=nr)
    blended = np.einsum("nk,nkij->nij", w.astype(np.float64), t[idx][:, :, :3, :3])
    want = np.einsum("nji,nj->ni", np.linalg.inv(blended), nr)
    want /= np.linalg.norm(want, axis=1, keepdims=True)
    np.testing.assert_allclose(nrm, want, atol=1e-4)
    np.testing.assert_allclose(pos, ref_lbs(v, idx, w, t), atol=1e-5)


@pytest.mark.parametrize("method", ["lbs", "dqs", "sbs", "cor"])
def test_streaming_buffers_threads_agree(mesh, method):
    v, nr, idx, w, weights, rng = mesh
    t = np.stack([rigid(rng, J) for _ in range(4)])
    batch, batch_n = dermis.skin(v, weights, t, method=method, normals=nr, threads=2)
    frames = list(dermis.skin_frames(v, weights, t, method=method, normals=nr, threads=1))
    assert len(frames) == 4
    for f, (p, n) in enumerate(frames):
        np.testing.assert_allclose(p, batch[f], atol=1e-6)
        np.testing.assert_allclose(n, batch_n[f], atol=1e-6)
    sk = dermis.Skinner(v, weights, J, method)
    out = np.zeros((4, len(v), 3), np.float32)
    got = sk.skin(t, out=out, threads=1)
    assert got is out
    np.testing.assert_allclose(out, batch, atol=1e-6)
    # Identity transforms return the rest mesh.
    np.testing.assert_allclose(dermis.skin(v, weights, np.eye(4)[None].repeat(J, 0), method=method), v, atol=1e-6)


def test_compact_weights_and_centres(mesh):
    v, nr, idx, w, weights, rng = mesh
    t = rigid(rng, J)
    ref = dermis.skin(v, weights, t)
    for prec, tol in [("u16", 1e-3), ("u8", 0.1)]:
        cw = dermis.CompactWeights(weights, prec)
        assert cw.bytes_per_vertex == {"u16": 16, "u8": 8}[prec]
        assert np.abs(dermis.skin(v, cw, t) - ref).max() < tol
    c = dermis.cor_centres(v, weights)
    assert c.shape == v.shape and np.isfinite(c).all()
    np.testing.assert_allclose(dermis.skin(v, weights, t, method="cor", centres=c), dermis.skin(v, weights, t, method="cor"), atol=1e-6)
    faces = np.arange(300 * 3).reshape(300, 3) % len(v)
    assert dermis.skin(v, weights, t, method="cor", faces=faces).shape == v.shape


def test_makehuman_lbs_matches_numpy_on_every_kernel(data_dir):
    """Positions-only LBS (the register-table kernel on AVX-512 hosts) and LBS with normals
    (the general kernel) both match numpy on the MakeHuman base mesh (163 joints, K = 8)."""
    mh = data_dir / "characters/makehuman"
    c = dermis.load_character(mh / "base.obj", skeleton=mh / "default.mhskel", weights=mh / "default_weights.mhw")
    v, w = c.vertices, c.weights
    t = rigid(np.random.default_rng(3), 163)
    ref = ref_lbs(v, np.asarray(w.indices), np.asarray(w.values), t)
    positions_only = dermis.Skinner(v, w, 163, "lbs")
    with_normals = dermis.Skinner(v, w, 163, "lbs", normals=c.normals)
    np.testing.assert_allclose(positions_only.skin(t[None])[0], ref, atol=1e-5)
    np.testing.assert_allclose(with_normals.skin(t[None])[0][0], ref, atol=1e-5)
    # Blocks cover all but chunk tails where the kernel runs, nothing elsewhere; the weight
    # bytes follow: 8 bytes of slots + 32 of f32 values in blocks, 48 (u16 + f32) outside.
    covered = positions_only.register_table_vertices
    assert with_normals.register_table_vertices == 0
    assert covered == 0 or covered > 0.97 * len(v)
    assert positions_only.weight_bytes_per_vertex == pytest.approx((40 * covered + 48 * (len(v) - covered)) / len(v))


def test_bad_input_raises_value_error_naming_the_element(mesh):
    v, nr, idx, w, weights, rng = mesh
    t = rigid(rng, J)
    bad = v.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match=r"vertices\[3\]"):
        dermis.skin(bad, weights, t)
    with pytest.raises(ValueError, match=r"weights.indices\["):
        dermis.skin(v, weights, t[:4])
    bt = t.copy()
    bt[1, 0, 0] = np.inf
    with pytest.raises(ValueError, match=r"transforms\[0, 1\]"):
        dermis.skin(v, weights, bt)
    with pytest.raises(ValueError, match="transforms"):
        dermis.skin(v, weights, t[:, :3])
    with pytest.raises(ValueError, match="method"):
        dermis.skin(v, weights, t, method="spline")
    with pytest.raises(ValueError, match="normals"):
        dermis.skin(v, weights, t, normals=nr[:10])
    with pytest.raises(ValueError, match="weights"):
        dermis.skin(v[:100], weights, t)
    with pytest.raises(ValueError, match="vertices"):
        dermis.skin(v[:, :2], weights, t)
    scaled = t.copy()
    scaled[2, :3, :3] *= 2
    with pytest.raises(ValueError, match=r"transforms\[0, 2\].*scale"):
        dermis.skin(v, weights, scaled, method="sbs")
    with pytest.raises(ValueError, match=r"faces\[0, 1\]"):
        dermis.skin(v, weights, t, method="cor", faces=np.array([[0, -1, 2]]))
    with pytest.raises(ValueError, match="out"):
        dermis.Skinner(v, weights, J).skin(t, out=np.zeros((5, 3), np.float32))
    with pytest.raises(TypeError, match="weights"):
        dermis.skin(v, "not weights", t)


def test_bench_cli_runs_every_method(tmp_path, capsys):
    out = tmp_path / "bench.json"
    rc = main(["bench", "skin", "--sizes", "3000", "--k", "4", "--threads", "1", "--min-time", "0.01", "--probe-mib", "8", "--json", str(out)])
    assert rc == 0
    data = json.loads(out.read_text())
    methods = {(r["impl"], r["method"]) for r in data["rows"]}
    assert {("dermis", m) for m in ["lbs", "dqs", "sbs", "cor"]} <= methods
    assert ("numpy", "lbs") in methods and ("numpy", "dqs") in methods
    assert data["probe"]["1"]["triad_gbps"] > 0
    assert "x numpy" in capsys.readouterr().out
