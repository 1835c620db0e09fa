"""The compiled-code cache is dropped when a package's sources change."""

from tidemark.jit_cache import drop_stale_cache


def test_cache_is_dropped_only_when_sources_change(tmp_path):
    (tmp_path / "a.py").write_text("x = 1\n")
    cache = tmp_path / "__pycache__"
    assert drop_stale_cache(tmp_path)  # first sight: no stamp yet
    (cache / "a.f-1.py311.nbi").write_bytes(b"index")
    assert not drop_stale_cache(tmp_path)
    assert (cache / "a.f-1.py311.nbi").exists()
    (tmp_path / "b.py").write_text("y = 2\n")
    assert drop_stale_cache(tmp_path)
    assert not (cache / "a.f-1.py311.nbi").exists()


def test_a_package_that_inlines_another_drops_its_cache_when_that_one_changes(tmp_path):
    world, noise = tmp_path / "world", tmp_path / "noise"
    world.mkdir()
    noise.mkdir()
    (world / "step.py").write_text("x = 1\n")
    (noise / "draw.py").write_text("y = 1\n")
    assert drop_stale_cache(world, inlined=("noise",))
    (world / "__pycache__" / "step.f-1.py311.nbi").write_bytes(b"index")
    assert not drop_stale_cache(world, inlined=("noise",))
    (noise / "draw.py").write_text("y = 2\n")
    assert drop_stale_cache(world, inlined=("noise",))
    assert not (world / "__pycache__" / "step.f-1.py311.nbi").exists()
