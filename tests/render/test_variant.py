import os
import subprocess
import sys

import pytest

from shakehead.errors import RenderError
from shakehead.render import variant


@pytest.mark.parametrize("path, v", [
    ("/usr/lib/x86_64-linux-gnu/libLLVM-19.so", 19),
    ("/usr/lib/x86_64-linux-gnu/libLLVM-15.so.1", 15),
    ("/usr/lib/x86_64-linux-gnu/libLLVM-14.0.6.so.1", 14),
    ("/usr/lib/libLLVM.so.19.1", 19),
    ("/usr/lib/llvm-18/lib/libLLVM.so", 18),
    ("/usr/lib/libLLVM.so", None),
])
def test_llvm_version_from_name(path, v):
    assert variant.llvm_version(path) == v


def test_bad_llvm_is_never_chosen(monkeypatch):
    monkeypatch.delenv("DRJIT_LIBLLVM_PATH", raising=False)
    monkeypatch.setattr(variant, "find_llvm_libraries",
                        lambda: ["/x/libLLVM-16.so", "/x/libLLVM-15.so.1", "/x/libLLVM-14.so"])
    monkeypatch.setattr(variant, "cuda_available", lambda: False)
    monkeypatch.setattr(variant, "probe_llvm", lambda p: pytest.fail("no probe for a known-bad version"))
    c = variant.choose("auto")
    assert c.variant == "scalar_rgb" and "apt-get install libllvm19" in c.reason
    with pytest.raises(RenderError, match="llvm_ad_rgb.*libllvm19"):
        variant.choose("llvm_ad_rgb")


def test_unknown_version_is_probed(monkeypatch):
    monkeypatch.delenv("DRJIT_LIBLLVM_PATH", raising=False)
    monkeypatch.setattr(variant, "find_llvm_libraries", lambda: ["/x/libLLVM.so"])
    monkeypatch.setattr(variant, "cuda_available", lambda: False)
    monkeypatch.setattr(variant, "probe_llvm", lambda p: True)
    c = variant.choose("auto")
    assert c.variant == "llvm_ad_rgb" and c.llvm_path == "/x/libLLVM.so"


def test_cuda_asked_without_gpu(monkeypatch):
    monkeypatch.setattr(variant, "cuda_available", lambda: False)
    with pytest.raises(RenderError, match="no CUDA device"):
        variant.choose("cuda_ad_rgb")


def test_bad_llvm_in_env_does_not_kill_a_probe(tmp_path):
    # a library that is not LLVM at all: the probe fails in its child, this process lives on
    fake = tmp_path / "libLLVM.so"
    fake.write_bytes(b"not a library")
    assert variant.probe_llvm(str(fake), timeout=120) is False


@pytest.mark.skipif(not os.path.exists("/usr/lib/x86_64-linux-gnu/libLLVM-15.so.1"), reason="no libLLVM 15 here")
def test_real_libllvm15_fails_its_probe_not_this_process():
    assert variant.probe_llvm("/usr/lib/x86_64-linux-gnu/libLLVM-15.so.1") is False


def test_scalar_fallback_renders_in_a_child(tmp_path):
    """With only bad LLVMs on the search path, auto picks scalar_rgb, says why, and renders."""
    code = (
        "import shakehead.render.variant as v\n"
        "v.find_llvm_libraries = lambda: ['/x/libLLVM-15.so.1']\n"
        "v.cuda_available = lambda: False\n"
        "c = v.choose('auto'); mi = v.activate(c)\n"
        "s = mi.load_dict({'type': 'scene', 'integrator': {'type': 'path'}, 'sensor': {'type': 'perspective',"
        " 'film': {'type': 'hdrfilm', 'width': 4, 'height': 4}}, 'e': {'type': 'constant'}})\n"
        "print(c.variant, float(mi.render(s, spp=1).numpy().mean()))\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "DRJIT_LIBLLVM_PATH"}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    name, mean = r.stdout.split()
    assert name == "scalar_rgb" and abs(float(mean) - 1.0) < 1e-3
