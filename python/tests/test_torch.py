"""doie.torch: the blend against the agents' own (bit for bit) and its gradient.
Skipped, saying so, when torch is not installed."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import doie


def test_import_doie_does_not_import_torch(tmp_path):
    code = "import sys, doie; assert 'torch' not in sys.modules, 'doie imported torch'"
    subprocess.run([sys.executable, "-c", code], check=True, cwd=tmp_path)


torch = pytest.importorskip("torch", reason="torch is not installed: the doie.torch tests were skipped (pip install torch to run them)")
import doie.torch as dt  # noqa: E402


def test_optimistic_is_the_agents_blend_bit_for_bit():
    rng = np.random.default_rng(0)
    q = rng.normal(0, 20, 10_000).astype(np.float32)
    k = rng.uniform(0, 1, 10_000).astype(np.float32)
    m = rng.normal(5, 5, 10_000).astype(np.float32)
    for clip in (True, False):
        got = dt.optimistic(torch.from_numpy(q), torch.from_numpy(k), torch.from_numpy(m), clip=clip)
        np.testing.assert_array_equal(got.numpy(), doie.blend(q, k, m, clip=clip))


def test_gradient_flows_through_q_only():
    q = torch.tensor([1.0, 5.0, 30.0], requires_grad=True)
    k = torch.tensor([1.0, 0.5, 0.2])
    out = dt.optimistic(q, k, 10.0)
    out.sum().backward()
    # d/dq = k where q < q_max; 0 where clipped.
    assert q.grad.tolist() == pytest.approx([1.0, 0.5, 0.0])
    q.grad = None
    dt.optimistic(q, k, 10.0, clip=False).sum().backward()
    assert q.grad.tolist() == pytest.approx([1.0, 0.5, 0.2])


def test_knownness_on_tensors():
    kn = doie.Knownness("pointmaze", settings={"explore.min_points": 0})
    s = torch.rand(50, 2) * 10
    a = torch.rand(50, 2) * 2 - 1
    kn.observe(s.numpy(), a.numpy())
    k = dt.knownness(kn, s, a)
    assert k.dtype == torch.float32 and k.shape == (50,)
    np.testing.assert_array_equal(k.numpy(), kn.knownness(s.numpy(), a.numpy()))


def test_example_agent_runs_a_few_episodes(tmp_path):
    example = Path(__file__).resolve().parents[1] / "examples" / "td3_doie.py"
    r = subprocess.run(
        [sys.executable, str(example), "--episodes", "3", "--learning-starts", "50",
         "--updates-per-episode", "2", "--batch-size", "16"],
        capture_output=True, text=True, cwd=tmp_path, timeout=600,
    )
    assert r.returncode == 0, r.stderr
    lines = [line for line in r.stdout.splitlines() if line.startswith("episode")]
    assert len(lines) == 3 and "covering set" in lines[-1] and "updates 6" in lines[-1]
