"""The first-run line: said with an empty kernel cache, not with a warm one."""

from conftest import require, run_module
from shakehead.render import kernel_cache as kc


def test_cache_folder_is_dr_jits():
    assert kc.cache_dir({"DRJIT_CACHE_DIR": "/x/cache", "HOME": "/home/u"}).as_posix() == "/x/cache"
    assert kc.cache_dir({"HOME": "/home/u"}).as_posix() == "/home/u/.drjit"
    assert kc.cache_dir({}) is None


def test_first_run_line_by_what_the_cache_holds(tmp_path):
    env = {"DRJIT_CACHE_DIR": str(tmp_path / "cache")}
    assert kc.first_run_line("llvm_ad_rgb", env) == kc.FIRST_RUN  # no folder yet
    (tmp_path / "cache").mkdir()
    assert kc.first_run_line("llvm_ad_rgb", env) == kc.FIRST_RUN  # an empty one
    (tmp_path / "cache" / "0f3a.cuda.v6.bin").write_bytes(b"")
    assert kc.first_run_line("llvm_ad_rgb", env) == kc.FIRST_RUN  # another backend's kernels only
    assert kc.first_run_line("cuda_ad_rgb", env) is None
    (tmp_path / "cache" / "9b1c.llvm.v6.bin").write_bytes(b"")
    assert kc.first_run_line("llvm_ad_rgb", env) is None and kc.cached_kernels("llvm_ad_rgb", tmp_path / "cache") == 1
    assert kc.first_run_line("scalar_rgb", {}) is None  # scalar variants compile nothing
    assert kc.first_run_line("llvm_ad_rgb", {}) == kc.NO_CACHE  # HOME unset: Dr.Jit keeps no cache


def test_line_with_an_empty_cache_and_not_with_a_warm_one(tmp_path, tiny_scene, monkeypatch):
    monkeypatch.setenv("DRJIT_CACHE_DIR", str(tmp_path / "kernels"))
    scene = tiny_scene(fpk=1)
    cold = run_module("shakehead.render", str(scene), "--out", str(tmp_path / "a"), "--no-video", "--no-progress")
    assert cold.returncode == 0, cold.stderr
    require("variant llvm" in cold.stderr or "variant cuda" in cold.stderr, f"no JIT variant here: {cold.stderr}")
    lines = cold.stderr.splitlines()
    assert kc.FIRST_RUN in lines, cold.stderr
    assert " frames in " in cold.stdout
    assert kc.cached_kernels("llvm_ad_rgb", tmp_path / "kernels") + kc.cached_kernels(
        "cuda_ad_rgb", tmp_path / "kernels") > 0
    warm = run_module("shakehead.render", str(scene), "--out", str(tmp_path / "b"), "--no-video", "--no-progress")
    assert warm.returncode == 0, warm.stderr
    assert "compil" not in warm.stderr, warm.stderr


def test_a_cache_of_other_kernels_says_what_it_compiled(tmp_path, tiny_scene, monkeypatch):
    """After an upgrade the cache holds kernels, none of them the ones needed: the start-up's kernel history
    tells, after the fact."""
    (tmp_path / "kernels").mkdir()
    (tmp_path / "kernels" / "00000000000000000000000000000000.llvm.v6.bin").write_bytes(b"x")
    monkeypatch.setenv("DRJIT_CACHE_DIR", str(tmp_path / "kernels"))
    r = run_module("shakehead.render", str(tiny_scene(fpk=1)), "--out", str(tmp_path / "a"), "--no-video",
                   "--no-progress")
    assert r.returncode == 0, r.stderr
    require("variant llvm" in r.stderr, f"not the llvm variant here: {r.stderr}")
    assert kc.FIRST_RUN not in r.stderr and "none of them in Dr.Jit's cache" in r.stderr, r.stderr


def test_new_settings_beside_a_warm_cache_are_not_a_first_run(tmp_path, tiny_scene, monkeypatch):
    """A frame size not rendered before compiles a kernel beside the ones found: no line."""
    monkeypatch.setenv("DRJIT_CACHE_DIR", str(tmp_path / "kernels"))
    for k, size in enumerate(("32x24", "40x30")):
        r = run_module("shakehead.render", str(tiny_scene(fpk=1)), "--size", size, "--out", str(tmp_path / f"{k}"),
                       "--no-video", "--no-progress")
        assert r.returncode == 0 and ("compil" in r.stderr) == (k == 0), r.stderr
