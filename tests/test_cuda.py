"""CPU and CUDA agree (runs where CUDA is present)."""

import numpy as np
import pytest

import pchands_warp as pw
from conftest import cuda_available

pytestmark = pytest.mark.skipif(not cuda_available(), reason="no CUDA device")


@pytest.mark.parametrize("name", pw.bundled_manipulators())
def test_fk_cpu_and_cuda_agree(name):
    m = pw.load_manipulator(name)
    q = m.sample(256, seed=0)
    cpu, gpu = pw.fk(m, q, device="cpu"), pw.fk(m, q, device="cuda:0")
    np.testing.assert_allclose(gpu.body_pos, cpu.body_pos, atol=1e-6)
    np.testing.assert_allclose(gpu.anchors, cpu.anchors, atol=1e-6)
    np.testing.assert_allclose(pw.jacobian(m, q, device="cuda:0"), pw.jacobian(m, q, device="cpu"), atol=1e-5)


def test_fk_many_on_cuda():
    ms = [pw.load_manipulator(n) for n in ("shadow_hand_right", "robotiq_2f85")]
    batches = [(m, m.sample(100, seed=1)) for m in ms]
    for cpu, gpu in zip(pw.fk_many(batches, device="cpu"), pw.fk_many(batches, device="cuda:0")):
        np.testing.assert_allclose(gpu.anchors, cpu.anchors, atol=1e-6)


def test_torch_cuda_gradients_match_cpu():
    torch = pytest.importorskip("torch")
    if not torch.cuda.is_available():
        pytest.skip("torch has no CUDA")
    m = pw.load_manipulator("shadow_hand_right")
    q_np = m.sample(8, seed=2)
    grads = []
    for dev in ("cpu", "cuda"):
        q = torch.tensor(q_np, dtype=torch.float32, device=dev, requires_grad=True)
        pw.fk(m, q).anchors.square().sum().backward()
        grads.append(q.grad.cpu().numpy())
    np.testing.assert_allclose(grads[1], grads[0], atol=1e-5)
